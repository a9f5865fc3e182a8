// Joint-angle curves: the three ISB angles of one joint against time, each with its ±1σ band, on a canvas.
// Keeps BUFFER_S seconds; shows WINDOW_S of them, ending at the newest sample (live) or where the
// scroll bar says.
const BUFFER_S = 120, WINDOW_S = 10;
const COLOURS = ["#2563eb", "#dc2626", "#16a34a"];
const SHORT = { "flexion/extension": "flex/ext", "abduction/adduction": "abd/add", "axial rotation": "rotation",
  "plane of elevation": "plane", "elevation": "elevation", "protraction/retraction": "prot/retr", "elevation/depression": "elev/depr" };

export class Curve {
  constructor(canvas) {
    this.canvas = canvas;
    this.clear("");
  }

  clear(joint) {
    this.joint = joint;
    this.t = [];
    this.deg = [];
    this.sig = [];
    this.names = ["", "", ""];
    this.updates = 0;
  }

  add(msg) {
    const j = msg.joints[this.joint];
    if (!j) return;
    if (msg.backlog) { this.t = []; this.deg = []; this.sig = []; }
    this.names = j.names;
    for (let i = 0; i < msg.t_s.length; i++) {
      if (this.t.length && msg.t_s[i] <= this.t[this.t.length - 1]) continue;
      this.t.push(msg.t_s[i]);
      this.deg.push(j.deg[i]);
      this.sig.push(j.sigma_deg[i]);
    }
    const t0 = this.t[this.t.length - 1] - BUFFER_S;
    let cut = 0;
    while (cut < this.t.length && this.t[cut] < t0) cut++;
    if (cut) { this.t.splice(0, cut); this.deg.splice(0, cut); this.sig.splice(0, cut); }
    this.updates += 1;
  }

  draw(scrollFraction) {
    const c = this.canvas, dpr = window.devicePixelRatio || 1;
    const w = c.clientWidth, h = c.clientHeight;
    if (c.width !== Math.round(w * dpr)) { c.width = Math.round(w * dpr); c.height = Math.round(h * dpr); }
    const g = c.getContext("2d");
    g.setTransform(dpr, 0, 0, dpr, 0, 0);
    g.clearRect(0, 0, w, h);
    g.fillStyle = "#111";
    g.font = "12px system-ui";
    g.fillText(this.joint ? this.joint.replace("_", " ") : "choose a joint", 6, 14);
    if (this.t.length < 2) { g.fillText("no angles yet", 6, 30); return; }
    const first = this.t[0], last = this.t[this.t.length - 1];
    const span = Math.max(0, last - first - WINDOW_S);
    const tEnd = first + Math.min(WINDOW_S, last - first) + span * scrollFraction, tStart = tEnd - WINDOW_S;
    let lo = Infinity, hi = -Infinity;
    for (let i = 0; i < this.t.length; i++) {
      if (this.t[i] < tStart || this.t[i] > tEnd) continue;
      for (let k = 0; k < 3; k++) {
        const s = Math.max(0, this.sig[i][k]);
        lo = Math.min(lo, this.deg[i][k] - s); hi = Math.max(hi, this.deg[i][k] + s);
      }
    }
    if (!isFinite(lo)) return;
    if (hi - lo < 20) { const m = (hi + lo) / 2; lo = m - 10; hi = m + 10; }
    const x = (t) => 40 + (w - 46) * (t - tStart) / WINDOW_S;
    const y = (d) => h - 14 - (h - 48) * (d - lo) / (hi - lo);
    g.strokeStyle = "#ddd"; g.fillStyle = "#666";
    for (const d of [lo, (lo + hi) / 2, hi]) { g.beginPath(); g.moveTo(40, y(d)); g.lineTo(w, y(d)); g.stroke(); g.fillText(d.toFixed(0) + "°", 2, y(d) + 4); }
    g.fillText(`${tStart.toFixed(1)}–${tEnd.toFixed(1)} s`, w - 110, h - 2);
    for (let k = 0; k < 3; k++) {
      const idx = [];
      for (let i = 0; i < this.t.length; i++) if (this.t[i] >= tStart && this.t[i] <= tEnd) idx.push(i);
      g.fillStyle = COLOURS[k] + "33";
      g.beginPath();
      idx.forEach((i, n) => { const s = Math.max(0, this.sig[i][k]); n ? g.lineTo(x(this.t[i]), y(this.deg[i][k] + s)) : g.moveTo(x(this.t[i]), y(this.deg[i][k] + s)); });
      for (let n = idx.length - 1; n >= 0; n--) { const i = idx[n], s = Math.max(0, this.sig[i][k]); g.lineTo(x(this.t[i]), y(this.deg[i][k] - s)); }
      g.fill();
      g.strokeStyle = COLOURS[k];
      g.beginPath();
      idx.forEach((i, n) => (n ? g.lineTo(x(this.t[i]), y(this.deg[i][k])) : g.moveTo(x(this.t[i]), y(this.deg[i][k]))));
      g.stroke();
      g.fillStyle = COLOURS[k];
      const lastI = idx[idx.length - 1];
      const label = lastI === undefined ? SHORT[this.names[k]] : `${SHORT[this.names[k]] || this.names[k]} ${this.deg[lastI][k].toFixed(0)}°±${Math.max(0, this.sig[lastI][k]).toFixed(0)}°`;
      g.fillText(label, 40 + k * ((w - 40) / 3), 28);
    }
  }
}

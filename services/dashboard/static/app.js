// The dashboard page: one WebSocket to the server (/ws) for live data, fetch() for calibration, history and
// the exercise view. Every panel says plainly when its source is down instead of showing old data as live.
import { Body3D } from "./body3d.js";
import { Curve } from "./curves.js";

const $ = (id) => document.getElementById(id);
const STALE_S = 2.0;
const dash = (window.imocapDash = {
  ws: null, connected: false, subject: "", overview: null, body: null, lastPoseWall: 0, lastPose: null,
  history: null, calibration: null, exercise: null, curves: [new Curve($("curve-a")), new Curve($("curve-b"))],
});

// ---------------------------------------------------------------- connection
function connect() {
  const ws = new WebSocket(`${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/ws`);
  dash.ws = ws;
  ws.onopen = () => { dash.connected = true; setBadge($("conn"), "up", "server connected"); sendChoice(); };
  ws.onclose = () => {
    dash.connected = false;
    setBadge($("conn"), "down", "server unreachable — reconnecting");
    setTimeout(connect, 1000);
  };
  ws.onmessage = (ev) => {
    const msg = JSON.parse(ev.data);
    const handler = HANDLERS[msg.type];
    if (handler) handler(msg);
  };
}

function send(obj) { if (dash.ws && dash.ws.readyState === 1) dash.ws.send(JSON.stringify(obj)); }
function sendChoice() { send({ watch: dash.subject, joints: dash.curves.map((c) => c.joint).filter(Boolean) }); }
function setBadge(el, cls, text) { el.className = `badge ${cls}`; el.textContent = text; }

const HANDLERS = {
  hello(msg) {
    if (!dash.body) dash.body = new Body3D($("view3d"), msg.skeleton);
    fillJoints(msg.joints);
  },
  overview(msg) { dash.overview = msg; showOverview(msg); },
  pose(msg) {
    if (msg.subject !== dash.subject) return;
    msg.received_ms = performance.timeOrigin + performance.now();
    dash.lastPoseWall = Date.now();
    dash.lastPose = msg;
    if (dash.history) return; // scrubbing a recording: live poses wait
    dash.body && dash.body.show(msg);
    const model = msg.model_id || "?";
    const param = /3param/.test(model) ? "3-parameter" : /6param/.test(model) ? "6-parameter" : model;
    setBadge($("mode"), msg.mode === "full" ? "up" : "warn", `${msg.mode || "?"} · ${param}`);
    const bad = popcount(msg.implausible);
    $("pose-info").textContent = `t ${(msg.t_ns / 1e9).toFixed(2)} s · latency ${msg.latency_ms} ms` + (bad ? ` · ${bad} implausible` : "");
  },
  angles(msg) {
    if (msg.subject !== dash.subject) return;
    for (const c of dash.curves) c.add(msg);
  },
  event(msg) {
    const li = document.createElement("li");
    li.textContent = `${new Date(msg.wall_ms).toLocaleTimeString()} ${msg.subject} ${msg.kind}: ${msg.message}`;
    $("event-list").prepend(li);
    while ($("event-list").children.length > 30) $("event-list").lastChild.remove();
  },
};

function popcount(x) { let n = 0; while (x) { n += x & 1; x >>>= 1; } return n; }

// ---------------------------------------------------------------- subjects, sensors, services
function showOverview(ov) {
  setBadge($("bus"), ov.bus.routers > 0 ? "up" : "down", ov.bus.routers > 0 ? "bus up" : "bus down (no router)");
  const sel = $("subject");
  const ids = ov.subjects.map((s) => s.id);
  if (!dash.subject && ids.length) { dash.subject = ov.subjects.find((s) => s.live)?.id || ids[0]; sendChoice(); }
  const opts = ids.map((id) => `<option value="${id}"${id === dash.subject ? " selected" : ""}>${id}</option>`).join("");
  if (sel.dataset.ids !== ids.join()) { sel.innerHTML = opts || '<option value="">no subject yet</option>'; sel.dataset.ids = ids.join(); }
  const bySite = {};
  for (const s of ov.subjects) (bySite[s.id.split("/")[0]] ||= []).push(s);
  $("subjects").innerHTML = Object.entries(bySite).map(([site, list]) =>
    `<li><b>${site}</b><ul>` + list.map((s) => `<li data-subject="${s.id}">${s.id.split("/")[1]} ` +
      (s.live ? `<span class="live">live</span> ${s.pose_hz} Hz` : `<span class="gone">no pose for ${s.pose_age_s ?? "?"} s</span>`) +
      (s.calibration ? ` · calibrated` : ` · not calibrated`) + `</li>`).join("") + "</ul></li>").join("") ||
    "<li>no subject on the bus yet</li>";
  const me = ov.subjects.find((s) => s.id === dash.subject);
  $("sensors").innerHTML = me && me.sensors.length ? me.sensors.map((x) =>
    `<li>${x.sensor} (${x.segment}): ` + (x.stale ? '<span class="gone">stale</span>' : '<span class="live">ok</span>') +
    (x.mag_disturbed ? ' <span class="warn">magnetometer disturbed</span>' : "") +
    (x.sigma_deg !== null ? ` σ ${x.sigma_deg}°` : "") + "</li>").join("")
    : `<li>${me && !me.segments_live ? '<span class="gone">no segment frames (anatomy down or not calibrated)</span>' : "–"}</li>`;
  $("services").innerHTML = ov.services.map((s) => {
    const rates = Object.entries(s.rates || {}).slice(0, 3).map(([k, v]) => `${k} ${Number(v).toFixed(0)}/s`).join(", ");
    const state = s.alive ? `<span class="live">${(s.state || "alive").toLowerCase()}</span>` : '<span class="gone">down</span>';
    return `<li>${s.service}/${s.instance}: ${state} ${rates}${s.errors.length ? ` <span class="warn">${s.errors.at(-1)}</span>` : ""}</li>`;
  }).join("") || "<li>no service heard</li>";
}

$("subject").onchange = (e) => { dash.subject = e.target.value; dash.curves.forEach((c) => c.clear(c.joint)); sendChoice(); };

// ---------------------------------------------------------------- what is down: said on the 3D view
function watchdog() {
  const ov = $("overlay");
  let why = "";
  if (!dash.connected) why = "dashboard server unreachable — reconnecting…";
  else if (dash.overview && dash.overview.bus.routers === 0) why = "the bus is down: no router reachable";
  else if (!dash.subject) why = "no subject on the bus yet";
  else if (!dash.history && Date.now() - dash.lastPoseWall > STALE_S * 1000) {
    const pose = dash.overview?.services.filter((s) => s.service === "pose" && s.alive).length;
    why = dash.lastPoseWall ? `no pose from ${dash.subject} for ${((Date.now() - dash.lastPoseWall) / 1000).toFixed(0)} s` : `waiting for poses of ${dash.subject}`;
    if (dash.overview && !pose) why += " — the pose service is down";
  }
  ov.hidden = !why;
  ov.textContent = why;
  if (dash.body) dash.body.setGrey(!!why);
}
setInterval(watchdog, 500);

// ---------------------------------------------------------------- curves
function fillJoints(joints) {
  const opts = joints.map((j) => `<option value="${j}">${j.replace("_", " ")}</option>`).join("");
  $("joint-a").innerHTML = opts; $("joint-b").innerHTML = opts; $("ex-joint").innerHTML = opts;
  $("joint-a").value = joints[0]; $("joint-b").value = joints[1] || joints[0]; $("ex-joint").value = joints[0];
  dash.curves[0].clear($("joint-a").value); dash.curves[1].clear($("joint-b").value);
  sendChoice();
}
$("joint-a").onchange = (e) => { dash.curves[0].clear(e.target.value); sendChoice(); };
$("joint-b").onchange = (e) => { dash.curves[1].clear(e.target.value); sendChoice(); };
$("scroll").oninput = () => { $("follow").checked = $("scroll").value === "100"; };
$("follow").onchange = (e) => { if (e.target.checked) $("scroll").value = 100; };
let drawnCurves = "";
function drawCurves() { // only when new angles came or the view moved: the 3D view keeps the frame budget
  const f = $("follow").checked ? 1 : Number($("scroll").value) / 100;
  const key = `${f}|${dash.curves.map((c) => `${c.joint}:${c.updates}:${c.canvas.clientWidth}`).join()}`;
  if (key !== drawnCurves) { drawnCurves = key; dash.curves.forEach((c) => c.draw(f)); }
  setTimeout(() => requestAnimationFrame(drawCurves), 100);
}
requestAnimationFrame(drawCurves);

// ---------------------------------------------------------------- guided calibration
async function post(url, body) {
  const r = await fetch(url, { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body) });
  return r.json();
}
async function calibrate(action) {
  if (!dash.subject) return showCalibration({ error: "choose a subject first" });
  let reply;
  try { reply = await post("/api/calibrate", { subject: dash.subject, action }); } catch (e) { reply = { error: `the dashboard server did not answer (${e})` }; }
  showCalibration(reply);
  return reply;
}
function showCalibration(r) {
  dash.calibration = r;
  const state = r.state || (r.error ? "error" : "–");
  $("cal-state").textContent = `state: ${state}` + (r.rejections ? ` (${r.rejections} refused)` : "");
  $("cal-message").textContent = r.error || r.message || "";
  $("cal-quality").textContent = r.quality ? Object.entries(r.quality).map(([k, v]) => `${k}: ${Number(v).toFixed(3)}`).join("\n") : "";
  $("cal-accept").disabled = state !== "captured";
  $("cal-cancel").disabled = !["waiting", "captured"].includes(state);
  $("step-ipose").className = state === "waiting" ? "active" : ["captured", "accepted"].includes(state) ? "done" : "";
  $("step-functional").className = "na";
  $("step-accept").className = state === "captured" ? "active" : state === "accepted" ? "done" : "";
}
let capturing = 0; // id of the running capture loop (0: none)
async function captureUntilStill(id) { // try to capture once a second until the subject has been still
  while (capturing === id) {
    await new Promise((r) => setTimeout(r, 1000));
    if (capturing !== id) return;
    const c = await calibrate("capture");
    if (c.state !== "waiting") { if (capturing === id) capturing = 0; return; }
  }
}
$("cal-start").onclick = async () => {
  capturing = 0;
  const r = await calibrate("start");
  if (r.state === "waiting") { capturing = Date.now(); captureUntilStill(capturing); }
};
$("cal-accept").onclick = async () => { capturing = 0; await calibrate("accept"); };
$("cal-cancel").onclick = async () => { capturing = 0; await calibrate("cancel"); };

// ---------------------------------------------------------------- exercise view
async function updateExercise() {
  if (!dash.subject || dash.history) return;
  const q = new URLSearchParams({ subject: dash.subject, joint: $("ex-joint").value, angle: $("ex-angle").value, seconds: 60,
    target_min: $("ex-min").value, target_max: $("ex-max").value, invert: $("ex-invert").checked ? 1 : 0 });
  try {
    const r = await (await fetch(`/api/exercise?${q}`)).json();
    dash.exercise = r;
    if (r.error) { $("ex-summary").textContent = r.error; return; }
    const s = r.summary;
    $("ex-summary").textContent = `${r.joint.replace("_", " ")} ${r.angle}, last ${r.seconds} s: ${s.count} repetition(s)` +
      (s.count ? `, ROM mean ${s.rom_mean_deg}° (min ${s.rom_min_deg}°)` : "") + (s.reached !== null ? `, ${s.reached} reached the target` : "");
    $("ex-table").tBodies[0].innerHTML = r.repetitions.map((p, i) => `<tr><td>${i + 1}</td><td>${p.peak_s.toFixed(1)}</td><td>${p.min_deg.toFixed(0)}</td>` +
      `<td>${p.max_deg.toFixed(0)}</td><td>${p.rom_deg.toFixed(0)}</td><td class="${p.reached ? "yes" : "no"}">${p.reached ? "reached" : `${Math.round(100 * p.coverage)} %`}</td></tr>`).join("");
  } catch (e) { $("ex-summary").textContent = `exercise view unavailable (${e})`; }
}
setInterval(updateExercise, 2000);

// ---------------------------------------------------------------- session history
async function getJSON(url) {
  const r = await fetch(url);
  const body = await r.json();
  if (!r.ok) throw new Error(body.error || r.statusText);
  return body;
}
$("hist-refresh").onclick = async () => {
  $("hist-state").textContent = "asking the store… (it reads its files: a long recording takes a while)";
  try {
    const r = await getJSON(`/api/sessions?subject=${encodeURIComponent(dash.subject)}`);
    $("hist-sessions").innerHTML = r.sessions.map((s, i) => `<option value="${i}">${s.session}-${s.part}${s.active ? " (recording)" : ""} · ${s.messages} msgs</option>`).join("");
    $("hist-sessions").dataset.list = JSON.stringify(r.sessions);
    $("hist-state").textContent = `${r.sessions.length} session file(s) of ${dash.subject}`;
  } catch (e) { $("hist-state").textContent = `history unavailable: ${e.message}`; }
};
$("hist-open").onclick = async () => {
  const list = JSON.parse($("hist-sessions").dataset.list || "[]");
  const s = list[Number($("hist-sessions").value)];
  if (!s) { $("hist-state").textContent = "list the sessions and pick one first"; return; }
  const range = s.end_ns > s.start_ns ? `&from=${s.start_ns}&to=${s.end_ns + 1}` : "";
  const base = `subject=${encodeURIComponent(dash.subject)}${range}`;
  $("hist-state").textContent = "loading the session's poses from the store…";
  try {
    const r = await getJSON(`/api/session?${base}`);
    if (!r.t_s.length) { $("hist-state").textContent = "this session holds no pose frames"; return; }
    dash.history = r;
    $("hist-scrub").max = r.t_s.length - 1;
    $("hist-scrub").value = 0;
    showHistoryFrame(0);
    $("export-csv").href = `/api/export?${base}&format=csv`; $("export-bvh").href = `/api/export?${base}&format=bvh`;
    $("export-csv").classList.remove("disabled"); $("export-bvh").classList.remove("disabled");
    $("hist-state").textContent = `opened ${s.session}-${s.part}: ${r.frames} pose frames (${r.t_s.length} shown)`;
  } catch (e) { $("hist-state").textContent = `could not open: ${e.message}`; }
};
function showHistoryFrame(i) {
  const h = dash.history;
  if (!h || !dash.body) return;
  dash.body.show({ rv: h.rv[i], sigma_deg: h.sigma_deg[i], implausible: h.implausible[i] });
  $("hist-time").textContent = `${(h.t_s[i] - h.t_s[0]).toFixed(1)} s of ${(h.t_s.at(-1) - h.t_s[0]).toFixed(1)} s · ${h.mode[i]}`;
  $("pose-info").textContent = "recorded session";
}
$("hist-scrub").oninput = (e) => showHistoryFrame(Number(e.target.value));
$("hist-live").onclick = () => { dash.history = null; $("hist-time").textContent = "–"; $("hist-state").textContent = "live"; };

connect();

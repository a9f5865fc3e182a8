// The 3D body: the SMPL skeleton (rest offsets from the server's hello) posed by PoseFrame exp-maps,
// each joint a sphere coloured by its σ, implausible joints ringed. Draws on requestAnimationFrame only the
// newest pose it was given (older ones are dropped), and records when each pose was drawn (window.imocapStats.drawn:
// [t_ns, drawn wall ms, received wall ms, the bridge's wall ms]).
import * as THREE from "./vendor/three.min.js";

const SIGMA_MID_DEG = 6, SIGMA_BAD_DEG = 17.2; // 0.1 and 0.3 rad (the pose service's uncertain threshold)
// Renders every new pose on the next animation frame. ?min_frame_ms=N spaces renders by N ms instead: measured
// worse on the 2-core machine (p50 93-119 ms vs 60-61 ms at 30 ms; docs/benchmarks.md, Dashboard), kept as a knob.
const MIN_FRAME_MS = Number(new URLSearchParams(location.search).get("min_frame_ms") ?? 0);

export function sigmaColour(deg) {
  if (deg === null || deg === undefined || deg < 0) return 0x9ca3af;
  if (deg < SIGMA_MID_DEG) return 0x22c55e;
  if (deg < SIGMA_BAD_DEG) return 0xeab308;
  return 0xef4444;
}

function quatFromRotvec(x, y, z, out) {
  const a = Math.hypot(x, y, z);
  if (a < 1e-12) return out.set(0, 0, 0, 1);
  const s = Math.sin(a / 2) / a;
  return out.set(x * s, y * s, z * s, Math.cos(a / 2));
}

export class Body3D {
  constructor(container, skeleton) {
    this.container = container;
    this.parents = skeleton.parents;
    this.offsets = skeleton.offsets.map((o) => new THREE.Vector3(o[0], o[1], o[2]));
    this.n = this.parents.length;
    this.pending = null;
    this.grey = false;
    window.imocapStats = window.imocapStats || { drawn: [], frames: 0 };
    try {
      this.renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
    } catch (e) {
      this.renderer = null;
      container.querySelector(".overlay").textContent = "this browser has no WebGL: the 3D view is unavailable";
      return;
    }
    this.scene = new THREE.Scene();
    this.scene.background = new THREE.Color(0x0f172a);
    this.camera = new THREE.PerspectiveCamera(40, 1, 0.05, 50);
    this.camera.position.set(1.6, 0.35, 3.1);
    this.camera.lookAt(0, -0.1, 0);
    const grid = new THREE.GridHelper(4, 16, 0x334155, 0x1e293b);
    grid.position.y = -0.98;
    this.scene.add(grid);
    const sphere = new THREE.SphereGeometry(0.035, 12, 8);
    const ring = new THREE.RingGeometry(0.055, 0.075, 20);
    this.joints = [];
    this.rings = [];
    for (let j = 0; j < this.n; j++) {
      const m = new THREE.Mesh(sphere, new THREE.MeshBasicMaterial({ color: 0x9ca3af }));
      this.scene.add(m);
      this.joints.push(m);
      const r = new THREE.Mesh(ring, new THREE.MeshBasicMaterial({ color: 0xd946ef, side: 2 }));
      r.visible = false;
      this.scene.add(r);
      this.rings.push(r);
    }
    const bones = new THREE.BufferGeometry();
    this.bonePos = new Float32Array(this.n * 2 * 3);
    bones.setAttribute("position", new THREE.BufferAttribute(this.bonePos, 3));
    this.bones = new THREE.LineSegments(bones, new THREE.LineBasicMaterial({ color: 0xe2e8f0 }));
    this.scene.add(this.bones);
    container.appendChild(this.renderer.domElement);
    this.q = Array.from({ length: this.n }, () => new THREE.Quaternion());
    this.p = Array.from({ length: this.n }, () => new THREE.Vector3());
    this.tmpQ = new THREE.Quaternion();
    this.tmpV = new THREE.Vector3();
    new ResizeObserver(() => this.resize()).observe(container);
    this.resize();
    const loop = () => { this.frame(); requestAnimationFrame(loop); };
    requestAnimationFrame(loop);
  }

  resize() {
    if (!this.renderer) return;
    const w = this.container.clientWidth, h = this.container.clientHeight;
    this.renderer.setSize(w, h, false);
    this.camera.aspect = w / Math.max(h, 1);
    this.camera.updateProjectionMatrix();
    this.dirty = true;
  }

  show(pose) { this.pending = pose; }

  setGrey(grey) { if (grey !== this.grey) { this.grey = grey; this.dirty = true; } }

  frame() {
    if (!this.renderer) return;
    const now = performance.now();
    if (now - (this.renderedAt || 0) < MIN_FRAME_MS) return; // leave the main thread time for the messages
    const pose = this.pending;
    if (pose) {
      this.pending = null;
      this.apply(pose);
    }
    if (pose || this.dirty) {
      this.renderedAt = now;
      this.renderer.render(this.scene, this.camera);
      this.dirty = false;
    }
    if (pose && pose.t_ns !== undefined) {
      const s = window.imocapStats;
      s.frames += 1;
      if (s.drawn.length < 50000) s.drawn.push([pose.t_ns, performance.timeOrigin + performance.now(), pose.received_ms, pose.bridge_ms]);
    }
  }

  apply(pose) {
    const rv = pose.rv;
    for (let j = 0; j < this.n; j++) {
      const local = quatFromRotvec(rv[3 * j], rv[3 * j + 1], rv[3 * j + 2], this.tmpQ);
      const par = this.parents[j];
      if (par < 0) {
        this.q[j].copy(local);
        this.p[j].set(0, 0, 0);
      } else {
        this.q[j].multiplyQuaternions(this.q[par], local);
        this.tmpV.copy(this.offsets[j]).applyQuaternion(this.q[par]);
        this.p[j].addVectors(this.p[par], this.tmpV);
      }
    }
    for (let j = 0; j < this.n; j++) {
      this.joints[j].position.copy(this.p[j]);
      const sig = pose.sigma_deg ? pose.sigma_deg[j] : null;
      this.joints[j].material.color.setHex(this.grey ? 0x64748b : sigmaColour(sig));
      const bad = ((pose.implausible >>> j) & 1) === 1;
      this.rings[j].visible = bad;
      if (bad) { this.rings[j].position.copy(this.p[j]); this.rings[j].lookAt(this.camera.position); }
      const par = this.parents[j], k = 6 * j;
      const a = par < 0 ? this.p[j] : this.p[par];
      this.bonePos.set([a.x, a.y, a.z, this.p[j].x, this.p[j].y, this.p[j].z], k);
    }
    this.bones.geometry.attributes.position.needsUpdate = true;
  }
}

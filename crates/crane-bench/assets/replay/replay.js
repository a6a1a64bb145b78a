// The replay page's script (see crates/crane-bench/src/replay.rs). World frame: metres,
// z up, as in the simulation. The crane's links are moved by forward kinematics from
// the traced joints; rope, hook and payload are placed where the trace puts them.
//
// Test hook, `window.replay`:
//   ready        true once the first episode is drawn
//   errors       messages of uncaught errors and rejected promises
//   targets()    [{scenario, episode, planners: [...]}] in the page's order
//   select(scenario, episode, planner)   shows that traced episode
//   seek(t)      moves to t seconds (clamped to the episode) and draws the frame
//   setVisible(part, on)   hides or shows the "payload" or the "crane" and redraws
//   state()      the shown episode, time and row, and for the payload, tip, hook and
//                crane column their world position in the scene graph, their pixel
//                (CSS px, page coordinates) and whether they are the nearest object
//                along the camera ray through it; `trace` holds the row's values.

const errors = [];
window.addEventListener("error", (e) => errors.push(String(e.message || e)));
window.addEventListener("unhandledrejection", (e) => errors.push(String(e.reason)));
const replay = { ready: false, errors };
window.replay = replay;

const text = (id) => document.getElementById(id).textContent;
const blobUrl = (src) => URL.createObjectURL(new Blob([src], { type: "text/javascript" }));
const coreUrl = blobUrl(text("three-core"));
const THREE = await import(blobUrl(text("three-module").split('"./three.core.min.js"').join(JSON.stringify(coreUrl))));
const DATA = JSON.parse(text("replay-data"));

// ---------- data ----------
// Little-endian 4-byte numbers from base64, as crates/crane-bench/src/trace.rs writes them.
function decode(b64, Kind, get) {
  const bin = atob(b64);
  const dv = new DataView(new ArrayBuffer(bin.length));
  for (let i = 0; i < bin.length; i++) dv.setUint8(i, bin.charCodeAt(i));
  const out = new Kind(bin.length / 4);
  for (let i = 0; i < out.length; i++) out[i] = get.call(dv, i * 4, true);
  return out;
}
const f32 = (b64) => decode(b64, Float32Array, DataView.prototype.getFloat32);
const u32 = (b64) => decode(b64, Uint32Array, DataView.prototype.getUint32);

const PALETTE = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22"];
// A PPO model's training seeds are one entry of the legend and the planner list, in
// one colour; the seed is chosen beside the planner.
const models = [...new Set(DATA.episodes.map((e) => e.model))];
const modelColor = (m) => PALETTE[models.indexOf(m) % PALETTE.length];

for (const ep of DATA.episodes) {
  ep.values = f32(ep.data);
  delete ep.data;
  ep.k = ep.columns.length;
  ep.col = Object.fromEntries(ep.columns.map((c, i) => [c, i]));
  ep.duration = ep.values[(ep.rows - 1) * ep.k + ep.col.time_s];
}
const targetKey = (s, e) => s + "\u0000" + e;
const targets = [];
for (const ep of DATA.episodes) {
  const key = targetKey(ep.scenario, ep.episode);
  let t = targets.find((x) => x.key === key);
  if (!t) {
    t = { key, scenario: ep.scenario, episode: ep.episode, episodes: [] };
    targets.push(t);
  }
  t.episodes.push(ep);
}

// ---------- scene ----------
const view = document.getElementById("view");
const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio || 1);
view.appendChild(renderer.domElement);
const scene = new THREE.Scene();
scene.background = new THREE.Color("#e9eef3");
const camera = new THREE.PerspectiveCamera(45, 1, 0.1, 500);
camera.up.set(0, 0, 1);
scene.add(new THREE.HemisphereLight("#ffffff", "#8d8a80", 1.6));
const sun = new THREE.DirectionalLight("#ffffff", 1.8);
sun.position.set(-12, -18, 30);
scene.add(sun);

const COLORS = {
  crane: "#d9480f",
  payload: "#c8a165",
  hook: "#2f3337",
  rope: "#1d2125",
  truck: "#35507a",
  obstacle: "#7d8793",
  environment: "#a39074",
  ground: "#cfd6c4",
  target: "#2e9e5b",
  collision: "#e11d48",
};
const lambert = (c, extra = {}) => new THREE.MeshLambertMaterial({ color: c, ...extra });

function meshGeometry(m) {
  const g = new THREE.BufferGeometry();
  g.setAttribute("position", new THREE.BufferAttribute(f32(m.positions), 3));
  g.setIndex(new THREE.BufferAttribute(u32(m.indices), 1));
  g.computeVertexNormals();
  return g;
}
function linkGeometry(g) {
  switch (g.type) {
    case "box": {
      const h = g.half_extents;
      return new THREE.BoxGeometry(2 * h[0], 2 * h[1], 2 * h[2]);
    }
    case "cylinder":
      return new THREE.CylinderGeometry(g.radius, g.radius, 2 * g.half_height, 24).rotateX(Math.PI / 2);
    case "capsule":
      return new THREE.CapsuleGeometry(g.radius, 2 * g.half_height, 6, 16).rotateX(Math.PI / 2);
    default:
      return new THREE.SphereGeometry(g.radius, 16, 12);
  }
}
const setPose = (o, p, q) => {
  o.position.set(p[0], p[1], p[2]);
  o.quaternion.set(q[0], q[1], q[2], q[3]);
};

// One group per scenario, built when first shown.
const built = {};
function buildScene(name) {
  if (built[name]) return built[name];
  const sc = DATA.scenes[name];
  const root = new THREE.Group();
  for (const it of sc.items) {
    let obj;
    if (it.plane) {
      obj = new THREE.Mesh(new THREE.PlaneGeometry(120, 120), lambert(COLORS.ground));
      obj.position.set(it.position[0], it.position[1], it.position[2] - 0.001);
    } else {
      const mat = lambert(COLORS[it.kind] || COLORS.obstacle, it.kind === "obstacle" ? { transparent: true, opacity: 0.85 } : {});
      obj = new THREE.Mesh(meshGeometry(it.mesh), mat);
      setPose(obj, it.position, it.quaternion);
    }
    obj.name = it.name;
    obj.userData.part = "scene";
    root.add(obj);
  }
  const frames = { column: new THREE.Group(), boom: new THREE.Group(), extension: new THREE.Group() };
  const craneMat = lambert(COLORS.crane);
  for (const l of sc.crane.links) {
    const m = new THREE.Mesh(linkGeometry(l.geometry), craneMat);
    setPose(m, l.position, l.quaternion);
    m.name = l.link;
    m.userData.part = l.link === "column" ? "column" : "crane";
    frames[l.frame].add(m);
  }
  for (const f of Object.values(frames)) root.add(f);
  // The target region (a thin slab at the target height) and the episode's target.
  const tr = sc.target;
  const slab = new THREE.Mesh(
    new THREE.BoxGeometry(2 * tr.half_extents[0], 2 * tr.half_extents[1], 0.02),
    new THREE.MeshBasicMaterial({ color: COLORS.target, transparent: true, opacity: 0.22, depthWrite: false }),
  );
  slab.position.set(tr.center[0], tr.center[1], tr.center[2]);
  slab.raycast = () => {};
  root.add(slab);
  const goal = new THREE.Mesh(
    new THREE.SphereGeometry(tr.reach_tol_m, 20, 12),
    new THREE.MeshBasicMaterial({ color: COLORS.target, wireframe: true }),
  );
  goal.raycast = () => {};
  root.add(goal);
  // The load.
  const pl = sc.payload;
  const payload = new THREE.Mesh(
    new THREE.CylinderGeometry(pl.radius_m, pl.radius_m, pl.length_m, 24).rotateZ(-Math.PI / 2),
    lambert(COLORS.payload),
  );
  payload.name = "payload";
  payload.userData.part = "payload";
  const hook = new THREE.Mesh(new THREE.SphereGeometry(sc.hook.radius_m, 16, 12), lambert(COLORS.hook));
  hook.name = "hook";
  hook.userData.part = "hook";
  // The rope: a unit cylinder per link (from the tip down to the hook), placed and
  // scaled each frame.
  const rope = new THREE.Group();
  const ropeGeometry = new THREE.CylinderGeometry(1, 1, 1, 8).translate(0, 0.5, 0);
  const ropeMaterial = lambert(COLORS.rope);
  rope.segment = (i) => {
    while (rope.children.length <= i) {
      const m = new THREE.Mesh(ropeGeometry, ropeMaterial);
      m.userData.part = "rope";
      rope.add(m);
    }
    return rope.children[i];
  };
  const sling = new THREE.Line(new THREE.BufferGeometry().setFromPoints([new THREE.Vector3(), new THREE.Vector3()]), new THREE.LineBasicMaterial({ color: COLORS.rope }));
  sling.raycast = () => {};
  root.add(payload, hook, rope, sling);
  const marker = new THREE.Group();
  // Drawn over everything: a collision is seen through the obstacle it hit.
  const onTop = { color: COLORS.collision, depthTest: false, transparent: true };
  const ball = new THREE.Mesh(new THREE.SphereGeometry(0.22, 16, 12), new THREE.MeshBasicMaterial(onTop));
  const halo = new THREE.Mesh(new THREE.SphereGeometry(0.55, 16, 12), new THREE.MeshBasicMaterial({ ...onTop, wireframe: true }));
  ball.renderOrder = halo.renderOrder = 10;
  ball.userData.part = "marker";
  halo.raycast = () => {};
  marker.add(ball, halo);
  marker.visible = false;
  root.add(marker);
  const paths = new THREE.Group();
  root.add(paths);
  const b = { root, sc, frames, payload, hook, rope, sling, goal, marker, paths };
  built[name] = b;
  scene.add(root);
  return b;
}

// ---------- kinematics ----------
const Z = new THREE.Vector3(0, 0, 1);
const Y = new THREE.Vector3(0, 1, 0);
function placeCrane(b, slew, luff, boomM) {
  const c = b.sc.crane;
  const so = new THREE.Vector3(...c.slew_origin);
  const qc = new THREE.Quaternion().setFromAxisAngle(Z, slew);
  b.frames.column.position.copy(so);
  b.frames.column.quaternion.copy(qc);
  const qb = qc.clone().multiply(new THREE.Quaternion().setFromAxisAngle(Y, -luff));
  const pb = new THREE.Vector3(...c.luff_origin).applyQuaternion(qc).add(so);
  b.frames.boom.position.copy(pb);
  b.frames.boom.quaternion.copy(qb);
  const pe = new THREE.Vector3(c.telescope_origin_m + boomM, 0, 0).applyQuaternion(qb).add(pb);
  b.frames.extension.position.copy(pe);
  b.frames.extension.quaternion.copy(qb);
  // Where the rope hangs: tip_offset_m + boom along the boom from the luff pivot.
  return new THREE.Vector3(c.tip_offset_m + boomM, 0, 0).applyQuaternion(qb).add(pb);
}

// ---------- current state ----------
let cur = null; // {target, ep, b}
let time = 0;
let playing = false;
let speed = 1;
const tmpA = new THREE.Vector3();

function sample(ep, t) {
  const { values, k, rows, col } = ep;
  let lo = 0;
  let hi = rows - 1;
  const T = (i) => values[i * k + col.time_s];
  if (t <= T(0)) hi = 0;
  else if (t >= T(rows - 1)) lo = hi = rows - 1;
  else {
    while (hi - lo > 1) {
      const mid = (lo + hi) >> 1;
      if (T(mid) <= t) lo = mid;
      else hi = mid;
    }
  }
  const a = lo;
  const bI = hi;
  const span = T(bI) - T(a);
  const w = span > 0 ? Math.min(1, Math.max(0, (t - T(a)) / span)) : 0;
  const v = (name) => values[a * k + col[name]] * (1 - w) + values[bI * k + col[name]] * w;
  const q0 = new THREE.Quaternion(values[a * k + col.payload_qx], values[a * k + col.payload_qy], values[a * k + col.payload_qz], values[a * k + col.payload_qw]);
  const q1 = new THREE.Quaternion(values[bI * k + col.payload_qx], values[bI * k + col.payload_qy], values[bI * k + col.payload_qz], values[bI * k + col.payload_qw]);
  const near = w < 0.5 ? a : bI;
  return {
    row: near,
    slew: v("slew_rad"),
    luff: v("luff_rad"),
    boom: v("boom_m"),
    tip: [v("tip_x_m"), v("tip_y_m"), v("tip_z_m")],
    hook: [v("hook_x_m"), v("hook_y_m"), v("hook_z_m")],
    payload: [v("payload_x_m"), v("payload_y_m"), v("payload_z_m")],
    quat: q0.slerp(q1, w),
    rope: Array.from({ length: ep.rope_links || 0 }, (_, i) => [v(`rope${i + 1}_x_m`), v(`rope${i + 1}_y_m`), v(`rope${i + 1}_z_m`)]),
    swing: v("swing_deg"),
    warning: values[near * k + col.warning] > 0.5,
    settling: values[near * k + col.settling] > 0.5,
  };
}

function pathLine(points, color, dashed) {
  const g = new THREE.BufferGeometry().setFromPoints(points.map((p) => new THREE.Vector3(p[0], p[1], p[2])));
  const mat = dashed
    ? new THREE.LineDashedMaterial({ color, dashSize: 0.35, gapSize: 0.25 })
    : new THREE.LineBasicMaterial({ color });
  const line = new THREE.Line(g, mat);
  if (dashed) line.computeLineDistances();
  line.raycast = () => {};
  return line;
}

function showPaths(b, target, ep) {
  b.paths.clear();
  for (const other of target.episodes) {
    const pts = [];
    for (let i = 0; i < other.rows; i++) {
      const o = i * other.k;
      pts.push([other.values[o + other.col.payload_x_m], other.values[o + other.col.payload_y_m], other.values[o + other.col.payload_z_m]]);
    }
    const line = pathLine(pts, modelColor(other.model), false);
    if (other !== ep) {
      line.material.transparent = true;
      line.material.opacity = 0.3;
    }
    b.paths.add(line);
  }
  if (ep.plan) b.paths.add(pathLine(ep.plan, modelColor(ep.model), true));
}

function draw() {
  if (!cur) return;
  const { ep, b } = cur;
  const s = sample(ep, time);
  placeCrane(b, s.slew, s.luff, s.boom);
  b.payload.position.set(...s.payload);
  b.payload.quaternion.copy(s.quat);
  b.hook.position.set(...s.hook);
  const tip = new THREE.Vector3(...s.tip);
  const hook = new THREE.Vector3(...s.hook);
  // The chain through the links' top ends, from the tip to the hook.
  const chain = [tip, ...s.rope.map((p) => new THREE.Vector3(...p)), hook];
  const r = Math.max(b.sc.rope.radius_m, 0.02);
  for (let i = 0; i + 1 < chain.length; i++) {
    const seg = b.rope.segment(i);
    const d = chain[i + 1].clone().sub(chain[i]);
    seg.visible = true;
    seg.position.copy(chain[i]);
    seg.quaternion.setFromUnitVectors(Y, d.clone().normalize());
    seg.scale.set(r, d.length(), r);
  }
  for (let i = chain.length - 1; i < b.rope.children.length; i++) b.rope.children[i].visible = false;
  const sp = b.sling.geometry.attributes.position;
  sp.setXYZ(0, hook.x, hook.y, hook.z);
  sp.setXYZ(1, s.payload[0], s.payload[1], s.payload[2]);
  sp.needsUpdate = true;
  b.hook.material.color.set(s.warning ? "#f59e0b" : COLORS.hook);
  const hit = ep.collision && time >= ep.duration - 1e-6;
  b.marker.visible = !!ep.collision && hit;
  scrub.value = ep.duration > 0 ? String(time / ep.duration) : "0";
  clock.textContent = `${time.toFixed(1)} / ${ep.duration.toFixed(1)} s`;
  status(ep, s, hit);
  renderer.render(scene, camera);
  drawSwing(s);
}

const statusEl = document.getElementById("status");
function status(ep, s, hit) {
  const parts = [];
  const cls = ep.success ? "good" : "bad";
  parts.push(`<b>${esc(ep.planner)}</b> on ${esc(ep.scenario)}, episode ${ep.episode}: <span class="${cls}">${esc(ep.outcome)}${ep.reached ? (ep.set_down ? ", set down" : ep.placed ? ", placed" : ", neither placed nor set down") : ""}</span>`);
  if (ep.detail) parts.push(esc(ep.detail));
  if (ep.collision) {
    const c = ep.collision;
    parts.push(`<span class="${hit ? "bad" : "warn"}">collision: ${esc(c.by)} hit ${esc(c.with)} at ${ep.duration.toFixed(1)} s${hit ? " (marked)" : ""}</span>`);
  }
  parts.push(`swing ${s.swing.toFixed(1)} deg`);
  if (s.warning) parts.push('<span class="warn">lidar warning</span>');
  if (s.settling) parts.push("placement window");
  statusEl.innerHTML = parts.join(" &middot; ");
}
function esc(s) {
  return String(s).replace(/[&<>"]/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;" })[c]);
}

// ---------- swing plot ----------
const swingCanvas = document.getElementById("swing");
function drawSwing(s) {
  const { target, ep, b } = cur;
  const dpr = window.devicePixelRatio || 1;
  const w = swingCanvas.clientWidth;
  const h = swingCanvas.clientHeight;
  if (swingCanvas.width !== Math.round(w * dpr)) swingCanvas.width = Math.round(w * dpr);
  if (swingCanvas.height !== Math.round(h * dpr)) swingCanvas.height = Math.round(h * dpr);
  const g = swingCanvas.getContext("2d");
  g.setTransform(dpr, 0, 0, dpr, 0, 0);
  g.clearRect(0, 0, w, h);
  const L = 48, R = 12, T = 10, B = 26;
  const tmax = Math.max(...target.episodes.map((e) => e.duration), 1);
  const thr = b.sc.limits.theta_thr_deg;
  let smax = thr;
  for (const e of target.episodes) for (let i = 0; i < e.rows; i++) smax = Math.max(smax, e.values[i * e.k + e.col.swing_deg]);
  smax = Math.ceil(smax / 5) * 5;
  const X = (t) => L + (t / tmax) * (w - L - R);
  const Yp = (v) => h - B - (v / smax) * (h - T - B);
  g.strokeStyle = "#d5dbe1";
  g.fillStyle = "#4b5563";
  g.font = "11px system-ui, sans-serif";
  g.lineWidth = 1;
  for (let v = 0; v <= smax; v += 5) {
    g.beginPath();
    g.moveTo(L, Yp(v));
    g.lineTo(w - R, Yp(v));
    g.stroke();
    g.fillText(String(v), 22, Yp(v) + 4);
  }
  const step = tmax > 60 ? 10 : 5;
  for (let t = 0; t <= tmax; t += step) g.fillText(`${t} s`, X(t) - 8, h - 8);
  g.save();
  g.translate(10, T + (h - T - B) / 2 + 30);
  g.rotate(-Math.PI / 2);
  g.fillText("swing (deg)", 0, 0);
  g.restore();
  g.setLineDash([4, 3]);
  g.strokeStyle = "#b42318";
  g.beginPath();
  g.moveTo(L, Yp(thr));
  g.lineTo(w - R, Yp(thr));
  g.stroke();
  g.setLineDash([]);
  for (const e of target.episodes) {
    g.strokeStyle = modelColor(e.model);
    g.globalAlpha = e === ep ? 1 : 0.3;
    g.lineWidth = e === ep ? 2 : 1;
    g.beginPath();
    for (let i = 0; i < e.rows; i++) {
      const o = i * e.k;
      const x = X(e.values[o + e.col.time_s]);
      const y = Yp(e.values[o + e.col.swing_deg]);
      if (i === 0) g.moveTo(x, y);
      else g.lineTo(x, y);
    }
    g.stroke();
    if (e.collision) {
      const x = X(e.duration);
      const y = Yp(e.values[(e.rows - 1) * e.k + e.col.swing_deg]);
      g.strokeStyle = COLORS.collision;
      g.beginPath();
      g.moveTo(x - 5, y - 5);
      g.lineTo(x + 5, y + 5);
      g.moveTo(x + 5, y - 5);
      g.lineTo(x - 5, y + 5);
      g.stroke();
    }
  }
  g.globalAlpha = 1;
  g.strokeStyle = "#111827";
  g.lineWidth = 1.5;
  g.beginPath();
  g.moveTo(X(time), T);
  g.lineTo(X(time), h - B);
  g.stroke();
  g.fillText(`${s.swing.toFixed(1)} deg`, Math.min(X(time) + 4, w - 60), T + 10);
}

// ---------- camera ----------
const orbit = { target: new THREE.Vector3(), r: 30, az: -2.2, el: 0.55 };
function frameCamera(b, ep) {
  const c = new THREE.Vector3(...b.sc.crane.slew_origin);
  const t = new THREE.Vector3(...ep.target);
  orbit.target.copy(c).add(t).multiplyScalar(0.5);
  orbit.target.z = Math.max(2, orbit.target.z);
  orbit.r = Math.max(14, c.distanceTo(t) * 1.5);
  const dir = t.clone().sub(c);
  orbit.az = Math.atan2(dir.y, dir.x) - Math.PI / 2 - 0.5;
  placeCamera();
}
function placeCamera() {
  const ce = Math.cos(orbit.el);
  camera.position.set(
    orbit.target.x + orbit.r * ce * Math.cos(orbit.az),
    orbit.target.y + orbit.r * ce * Math.sin(orbit.az),
    orbit.target.z + orbit.r * Math.sin(orbit.el),
  );
  camera.lookAt(orbit.target);
}
let drag = null;
renderer.domElement.addEventListener("pointerdown", (e) => {
  drag = { x: e.clientX, y: e.clientY, pan: e.shiftKey || e.button === 2 };
  renderer.domElement.setPointerCapture(e.pointerId);
});
renderer.domElement.addEventListener("pointermove", (e) => {
  if (!drag) return;
  const dx = e.clientX - drag.x;
  const dy = e.clientY - drag.y;
  drag.x = e.clientX;
  drag.y = e.clientY;
  if (drag.pan) {
    const right = new THREE.Vector3().setFromMatrixColumn(camera.matrix, 0);
    const up = new THREE.Vector3().setFromMatrixColumn(camera.matrix, 1);
    const k = orbit.r * 0.0015;
    orbit.target.addScaledVector(right, -dx * k).addScaledVector(up, dy * k);
  } else {
    orbit.az -= dx * 0.006;
    orbit.el = Math.min(1.5, Math.max(-0.1, orbit.el + dy * 0.006));
  }
  placeCamera();
  draw();
});
renderer.domElement.addEventListener("pointerup", () => (drag = null));
renderer.domElement.addEventListener("contextmenu", (e) => e.preventDefault());
renderer.domElement.addEventListener("wheel", (e) => {
  e.preventDefault();
  orbit.r = Math.min(200, Math.max(3, orbit.r * Math.exp(e.deltaY * 0.001)));
  placeCamera();
  draw();
}, { passive: false });

function resize() {
  const w = view.clientWidth;
  const h = view.clientHeight;
  renderer.setSize(w, h);
  camera.aspect = w / Math.max(1, h);
  camera.updateProjectionMatrix();
  draw();
}
window.addEventListener("resize", resize);

// ---------- controls ----------
const targetSel = document.getElementById("target");
const plannerSel = document.getElementById("planner");
const seedSel = document.getElementById("seed");
const seedLabel = document.getElementById("seed-label");
const playBtn = document.getElementById("play");
const speedSel = document.getElementById("speed");
const scrub = document.getElementById("scrub");
const clock = document.getElementById("clock");
targets.forEach((t, i) => {
  const o = document.createElement("option");
  o.value = String(i);
  const ok = t.episodes.filter((e) => e.success).length;
  o.textContent = `${t.scenario} #${t.episode} (${ok}/${t.episodes.length} succeed)`;
  targetSel.appendChild(o);
});
function fillPlanners(t, ep) {
  plannerSel.innerHTML = "";
  for (const m of [...new Set(t.episodes.map((e) => e.model))]) {
    const mine = t.episodes.filter((e) => e.model === m);
    const o = document.createElement("option");
    o.value = m;
    const ok = mine.filter((e) => e.success).length;
    o.textContent = mine[0].train_seed === null ? `${m}: ${mine[0].outcome}` : `${m}: ${ok}/${mine.length} seeds succeed`;
    plannerSel.appendChild(o);
  }
  plannerSel.value = ep.model;
  seedSel.innerHTML = "";
  const seeds = t.episodes.filter((e) => e.model === ep.model);
  for (const e of seeds) {
    const o = document.createElement("option");
    o.value = e.planner;
    o.textContent = e.train_seed === null ? e.planner : `seed ${e.train_seed}: ${e.outcome}`;
    seedSel.appendChild(o);
  }
  seedSel.value = ep.planner;
  seedLabel.hidden = ep.train_seed === null;
}
function legend() {
  const el = document.getElementById("legend");
  const items = models.map((m) => `<span><i style="background:${modelColor(m)}"></i>${esc(m)}</span>`);
  items.push(`<span><i style="background:${COLORS.target}"></i>target region and reach tolerance</span>`);
  items.push(`<span><i style="background:${COLORS.collision}"></i>collision</span>`);
  items.push("<span>solid: payload paths, dashed: planned tip path; drag to turn, shift-drag to pan, wheel to zoom</span>");
  el.innerHTML = items.join("");
}

function select(scenario, episode, planner) {
  const ti = targets.findIndex((t) => t.scenario === scenario && t.episode === episode);
  if (ti < 0) throw new Error(`no traced episode ${episode} of ${scenario}`);
  const t = targets[ti];
  const ep = t.episodes.find((e) => e.planner === planner) || t.episodes[0];
  const sameTarget = cur && cur.target === t;
  for (const [n, bb] of Object.entries(built)) bb.root.visible = n === scenario;
  const b = buildScene(scenario);
  b.root.visible = true;
  b.goal.position.set(...ep.target);
  if (ep.collision) b.marker.position.set(...ep.collision.point);
  if (!sameTarget) frameCamera(b, ep);
  cur = { target: t, ep, b };
  targetSel.value = String(ti);
  fillPlanners(t, ep);
  showPaths(b, t, ep);
  time = Math.min(time, ep.duration);
  if (!sameTarget) time = 0;
  draw();
}
function seek(t) {
  time = Math.min(Math.max(0, t), cur.ep.duration);
  draw();
}
targetSel.addEventListener("change", () => {
  const t = targets[Number(targetSel.value)];
  select(t.scenario, t.episode, seedSel.value);
});
plannerSel.addEventListener("change", () => {
  const t = cur.target;
  const first = t.episodes.find((e) => e.model === plannerSel.value);
  select(t.scenario, t.episode, first.planner);
});
seedSel.addEventListener("change", () => select(cur.target.scenario, cur.target.episode, seedSel.value));
speedSel.addEventListener("change", () => (speed = Number(speedSel.value)));
scrub.addEventListener("input", () => {
  playing = false;
  playBtn.textContent = "Play";
  seek(Number(scrub.value) * cur.ep.duration);
});
playBtn.addEventListener("click", () => {
  if (!playing && time >= cur.ep.duration) time = 0;
  playing = !playing;
  playBtn.textContent = playing ? "Pause" : "Play";
  last = performance.now();
});
let last = performance.now();
function tick(now) {
  if (playing && cur) {
    time += ((now - last) / 1000) * speed;
    if (time >= cur.ep.duration) {
      time = cur.ep.duration;
      playing = false;
      playBtn.textContent = "Play";
    }
    draw();
  }
  last = now;
  requestAnimationFrame(tick);
}

// ---------- test hook ----------
const raycaster = new THREE.Raycaster();
function probe(obj, part, world) {
  const ndc = world.clone().project(camera);
  const rect = renderer.domElement.getBoundingClientRect();
  const px = rect.left + ((ndc.x + 1) / 2) * rect.width;
  const py = rect.top + ((1 - ndc.y) / 2) * rect.height;
  raycaster.setFromCamera(new THREE.Vector2(ndc.x, ndc.y), camera);
  const hits = raycaster.intersectObjects(cur.b.root.children, true).filter((h) => h.object.visible);
  const first = hits.length ? hits[0].object : null;
  return {
    world: world.toArray(),
    pixel: [px, py],
    inView: Math.abs(ndc.x) < 1 && Math.abs(ndc.y) < 1 && ndc.z < 1,
    visible: !!first && (first === obj || first.userData.part === part),
  };
}
// Hides or shows the payload or the crane's structure, to tell in a screenshot which
// pixels they cover.
replay.setVisible = (part, on) => {
  const b = cur.b;
  const objs = part === "payload" ? [b.payload] : part === "crane" ? Object.values(b.frames) : [];
  if (!objs.length) throw new Error(`no part ${part}: payload or crane`);
  for (const o of objs) o.visible = on;
  draw();
};
// The marker is drawn over everything: it is in sight wherever it is in view.
function onTopProbe(world) {
  const p = probe(null, "marker", world);
  return { ...p, visible: p.inView };
}
replay.targets = () => targets.map((t) => ({ scenario: t.scenario, episode: t.episode, planners: t.episodes.map((e) => e.planner) }));
replay.select = (scenario, episode, planner) => {
  select(scenario, episode, planner);
  return replay.state();
};
replay.seek = (t) => {
  seek(t);
  return replay.state();
};
replay.state = () => {
  const { ep, b } = cur;
  const s = sample(ep, time);
  scene.updateMatrixWorld(true);
  const column = b.frames.column.children.find((m) => m.userData.part === "column");
  const colPos = column.getWorldPosition(new THREE.Vector3());
  const tipFk = placeCrane(b, s.slew, s.luff, s.boom);
  return {
    scenario: ep.scenario,
    planner: ep.planner,
    model: ep.model,
    legend: models.length,
    episode: ep.episode,
    time,
    duration: ep.duration,
    row: s.row,
    objects: {
      payload: probe(b.payload, "payload", b.payload.getWorldPosition(tmpA.clone())),
      hook: probe(b.hook, "hook", b.hook.getWorldPosition(tmpA.clone())),
      column: probe(column, "column", colPos),
      tip: { world: tipFk.toArray() },
      // Where each drawn rope segment starts: the tip, then each link's top end.
      rope: b.rope.children.filter((m) => m.visible).map((m) => m.getWorldPosition(new THREE.Vector3()).toArray()),
    },
    trace: { tip: s.tip, hook: s.hook, payload: s.payload, swing_deg: s.swing },
    collision: ep.collision,
    marker: b.marker.visible ? onTopProbe(b.marker.position.clone()) : null,
  };
};

legend();
const first = targets.reduce((a, t) => (t.episodes.length > a.episodes.length ? t : a), targets[0]);
const hash = new URLSearchParams(location.hash.slice(1));
const want = targets.find((t) => t.scenario === (hash.get("scenario") || first.scenario) && String(t.episode) === (hash.get("episode") || String(first.episode))) || first;
select(want.scenario, want.episode, hash.get("planner") || want.episodes[0].planner);
resize();
if (hash.get("t")) seek(Number(hash.get("t")));
requestAnimationFrame(tick);
replay.ready = true;

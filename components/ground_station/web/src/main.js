// Kestrel ground station page: three.js view of the map (z up, map frame, metres) fed over a
// WebSocket by kestrel_ground (GroundServer). Protocol: see docs/ground.md.
import * as THREE from "three";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";
import { VoxelLayer } from "./voxels.js";
import { PolyLine } from "./polyline.js";

const $ = (id) => document.getElementById(id);
const state = { generation: 0, voxels: 0, pathPoints: 0, rawPathPoints: 0, trajectory: 0, connected: false };
window.kestrelGround = state; // for debugging and tests

// ---------------------------------------------------------------- scene
const view = $("view");
let renderer = null;
try {
  renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(Math.min(window.devicePixelRatio, 2));
  view.appendChild(renderer.domElement);
} catch (e) {
  renderer = null;
  $("webgl-warning").style.display = "block";
  console.warn("WebGL unavailable:", e);
}
const scene = new THREE.Scene();
scene.background = new THREE.Color(0x101418);
const camera = new THREE.PerspectiveCamera(55, 1, 0.1, 2000);
camera.up.set(0, 0, 1); // REP-103: z up
camera.position.set(-28, -30, 26);
scene.add(new THREE.HemisphereLight(0xdfe8ff, 0x202428, 1.6));
const sun = new THREE.DirectionalLight(0xffffff, 1.4);
sun.position.set(20, -10, 40);
scene.add(sun);
const grid = new THREE.GridHelper(60, 60, 0x3a4652, 0x232b33);
grid.rotation.x = Math.PI / 2; // XY plane
scene.add(grid);
scene.add(new THREE.AxesHelper(2));
// Render on demand: only when something changed, and on slow (software) WebGL at most at a rate
// that leaves the page most of its time for handling data and input.
let dirty = true;
const invalidate = () => (dirty = true);
let controls = null;
if (renderer) {
  controls = new OrbitControls(camera, renderer.domElement);
  controls.target.set(0, 0, 0);
  controls.update();
  controls.addEventListener("change", invalidate);
}

const voxels = new VoxelLayer(scene);
const trajectory = new PolyLine(scene, 0x4fb3ff);
const rawPath = new PolyLine(scene, 0xff9f1c);
const smoothPath = new PolyLine(scene, 0x3ee07a);
smoothPath.line.position.z = 0.02; // draw above the raw path where they coincide

const vehicle = new THREE.Group();
{
  const body = new THREE.Mesh(new THREE.ConeGeometry(0.35, 1.0, 16), new THREE.MeshLambertMaterial({ color: 0xffffff }));
  body.rotation.z = -Math.PI / 2; // cone points +x (body forward)
  vehicle.add(body);
  vehicle.add(new THREE.AxesHelper(0.8));
  vehicle.visible = false;
  scene.add(vehicle);
}
const goal = new THREE.Group();
{
  goal.add(new THREE.Mesh(new THREE.SphereGeometry(0.35, 20, 12), new THREE.MeshLambertMaterial({ color: 0xff3b6b })));
  const stem = new THREE.BufferGeometry().setFromPoints([new THREE.Vector3(0, 0, 0), new THREE.Vector3(0, 0, -1)]);
  goal.stem = new THREE.Line(stem, new THREE.LineBasicMaterial({ color: 0xff3b6b }));
  goal.add(goal.stem);
  goal.visible = false;
  scene.add(goal);
}

function resize() {
  const w = view.clientWidth || 1, h = view.clientHeight || 1;
  camera.aspect = w / h;
  camera.updateProjectionMatrix();
  if (renderer) renderer.setSize(w, h, false);
  invalidate();
}
window.addEventListener("resize", resize);
resize();
let lastRenderAt = 0, lastRenderMs = 0;
function frame(now) {
  if (renderer && dirty && now - lastRenderAt >= 3 * lastRenderMs) {
    dirty = false;
    voxels.flush();
    const t0 = performance.now();
    renderer.render(scene, camera);
    lastRenderMs = performance.now() - t0;
    lastRenderAt = now;
    state.renders = (state.renders || 0) + 1;
    state.lastRenderMs = lastRenderMs;
  }
  requestAnimationFrame(frame);
}
requestAnimationFrame(frame);

// ---------------------------------------------------------------- panel
const fmt = (v, d = 2) => (typeof v === "number" && isFinite(v) ? v.toFixed(d) : "–");
const fmtP = (p) => p.map((v) => fmt(v, 2)).join(", ");
function updateCounters() {
  state.voxels = voxels.count;
  state.trajectory = trajectory.count;
  $("voxel-count").textContent = String(voxels.count);
  $("path-points").textContent = String(state.pathPoints);
  $("raw-path-points").textContent = String(state.rawPathPoints);
  $("traj-points").textContent = String(trajectory.count);
  $("voxel-size").textContent = voxels.size ? `${fmt(voxels.size, 3)} m` : "–";
}
function log(text) {
  const el = $("log");
  el.textContent = (text + "\n" + el.textContent).slice(0, 2000);
}
function clearAll() {
  voxels.clear();
  trajectory.set([]);
  rawPath.set([]);
  smoothPath.set([]);
  vehicle.visible = false;
  goal.visible = false;
  state.pathPoints = state.rawPathPoints = 0;
  $("health").tBodies[0].innerHTML = "";
  $("planner-status").textContent = "–";
  $("goal-pos").textContent = "–";
  $("vehicle-pos").textContent = "–";
  updateCounters();
}
function renderHealth(components) {
  const body = $("health").tBodies[0];
  body.innerHTML = "";
  for (const c of Array.isArray(components) ? components : []) {
    const tr = body.insertRow();
    const status = String(c.status ?? "");
    tr.insertCell().textContent = String(c.name ?? "?");
    tr.insertCell().textContent = fmt(c.rate_hz, 1);
    tr.insertCell().textContent = fmt(c.latency_ms, 2);
    const s = tr.insertCell();
    s.textContent = status + (c.detail ? ` (${c.detail})` : "");
    s.className = status;
  }
}
function renderPlanner(st) {
  if (!st || typeof st !== "object") return;
  state.planner = st; // the planner's own view (its goal, state), for tests and debugging
  const parts = [];
  if (st.state) parts.push(String(st.state));
  if (typeof st.path_length_m === "number") parts.push(`${fmt(st.path_length_m, 1)} m`);
  if (typeof st.replans === "number") parts.push(`${st.replans} replans`);
  if (typeof st.plan_ms === "number") parts.push(`${fmt(st.plan_ms, 1)} ms`);
  $("planner-status").textContent = parts.join(" · ") || JSON.stringify(st);
}

// ---------------------------------------------------------------- protocol
function onJson(msg) {
  switch (msg.type) {
    case "hello": // a (re)connect: the snapshot that follows replaces everything
      state.generation = msg.generation;
      clearAll();
      break;
    case "reset":
      state.generation = msg.generation;
      clearAll();
      log("data source restarted: state reset");
      break;
    case "trajectory":
      trajectory.set(msg.points);
      break;
    case "pose": {
      const [x, y, z] = msg.p;
      vehicle.position.set(x, y, z);
      vehicle.quaternion.set(msg.q[0], msg.q[1], msg.q[2], msg.q[3]);
      vehicle.visible = true;
      if (msg.append) trajectory.push(msg.p);
      $("vehicle-pos").textContent = fmtP(msg.p);
      break;
    }
    case "path":
      rawPath.set(msg.raw);
      smoothPath.set(msg.smoothed);
      state.rawPathPoints = msg.raw.length;
      state.pathPoints = msg.smoothed.length;
      state.pathEnd = msg.smoothed.length ? msg.smoothed[msg.smoothed.length - 1] : null;
      break;
    case "goal": {
      const [x, y, z] = msg.p;
      goal.position.set(x, y, z);
      goal.stem.scale.set(1, 1, Math.max(z, 0.01));
      goal.visible = true;
      $("goal-pos").textContent = fmtP(msg.p);
      state.goalHistory = [...(state.goalHistory || []).slice(-19), { p: msg.p, source: msg.source }];
      break;
    }
    case "stats":
      renderHealth(msg.components);
      break;
    case "planner":
      renderPlanner(msg.status);
      break;
    case "error":
      log("server: " + msg.message);
      break;
    default:
      break;
  }
  updateCounters();
  invalidate();
}

function onBinary(buffer) {
  const head = new DataView(buffer, 0, 20);
  const kind = head.getUint32(0, true);
  const size = head.getFloat32(4, true);
  const generation = head.getUint32(8, true);
  const nAdd = head.getUint32(12, true);
  const nRemove = head.getUint32(16, true);
  if (generation < state.generation) return; // from before a reset
  const coords = new Float32Array(buffer, 20, 3 * (nAdd + nRemove));
  if (kind === 1) voxels.clear();
  voxels.setSize(size);
  voxels.remove(coords.subarray(3 * nAdd));
  voxels.add(coords.subarray(0, 3 * nAdd));
  updateCounters();
  invalidate();
}

let socket = null;
let retryMs = 500;
function connect() {
  const proto = location.protocol === "https:" ? "wss:" : "ws:";
  socket = new WebSocket(`${proto}//${location.host}/ws`);
  socket.binaryType = "arraybuffer";
  socket.onopen = () => {
    retryMs = 500;
    state.connected = true;
    $("conn-status").textContent = "connected";
    $("conn-status").className = "ok";
  };
  socket.onmessage = (ev) => {
    try {
      if (typeof ev.data === "string") onJson(JSON.parse(ev.data));
      else onBinary(ev.data);
    } catch (e) {
      log("bad message: " + e);
    }
  };
  socket.onclose = () => {
    state.connected = false;
    $("conn-status").textContent = `disconnected, retrying in ${(retryMs / 1000).toFixed(1)} s`;
    $("conn-status").className = "bad";
    setTimeout(connect, retryMs);
    retryMs = Math.min(retryMs * 2, 8000);
  };
}
connect();

// ---------------------------------------------------------------- goals
function sendGoal(x, y, z) {
  if (![x, y, z].every((v) => Number.isFinite(v))) {
    log("goal: x, y and z must be numbers");
    return false;
  }
  if (!socket || socket.readyState !== WebSocket.OPEN) {
    log("goal not sent: not connected");
    return false;
  }
  socket.send(JSON.stringify({ type: "set_goal", x, y, z }));
  state.goalsSent = (state.goalsSent || 0) + 1;
  state.bufferedAmount = socket.bufferedAmount;
  return true;
}
state.sendGoal = sendGoal;
$("goal-form").addEventListener("submit", (ev) => {
  ev.preventDefault();
  sendGoal(parseFloat($("goal-x").value), parseFloat($("goal-y").value), parseFloat($("goal-z").value));
});
if (renderer) {
  // A click (not an orbit drag) on the ground plane z = 0 sets x, y; z comes from the form.
  const canvas = renderer.domElement;
  let down = null;
  canvas.addEventListener("pointerdown", (ev) => (down = { x: ev.clientX, y: ev.clientY }));
  canvas.addEventListener("pointerup", (ev) => {
    if (!down || Math.hypot(ev.clientX - down.x, ev.clientY - down.y) > 4) return;
    const r = canvas.getBoundingClientRect();
    const ndc = new THREE.Vector2(((ev.clientX - r.left) / r.width) * 2 - 1, -((ev.clientY - r.top) / r.height) * 2 + 1);
    const ray = new THREE.Raycaster();
    ray.setFromCamera(ndc, camera);
    const hit = new THREE.Vector3();
    if (!ray.ray.intersectPlane(new THREE.Plane(new THREE.Vector3(0, 0, 1), 0), hit)) return;
    $("goal-x").value = hit.x.toFixed(2);
    $("goal-y").value = hit.y.toFixed(2);
    sendGoal(hit.x, hit.y, parseFloat($("goal-z").value));
  });
}

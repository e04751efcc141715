// The spacetime viewer: reads the motion that spacetime.viz wrote into <script id="motion">, draws
// the character's shapes, the floor, contact forces and the centre-of-mass path with three.js, and
// plots torques and contact forces under the 3D view with a cursor that follows the scrubber.
// Built by esbuild into one script (npm run build), inlined by spacetime.viz into viewer.html.
import * as THREE from "three";
import { OrbitControls } from "three/examples/jsm/controls/OrbitControls.js";
import { runEditor } from "./editor.js";

function decode(b64, Type) {
  const bin = atob(b64);
  const bytes = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
  return new Type(bytes.buffer);
}

const T_START = performance.now();

// the viewer, on its first motion: inline in viewer.html, or the first one the editor's server
// sends (spacetime edit), which replaces it after every solve (setMotion)
function boot(first) {
let data = first;
let F = data.t.length;
const NB = data.bodies.length;
let pose = decode(data.pose, Float32Array); // F × NB × 7 (x y z qw qx qy qz)
let com = decode(data.com, Float32Array); // F × 3
let C = data.contacts.names.length;
let cpoint = decode(data.contacts.point, Float32Array); // F × C × 3
let cforce = decode(data.contacts.force, Float32Array); // F × C × 3

// ------------------------------------------------------------------ scene
const view = document.getElementById("view");
const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
// shadows come on after the first frame is drawn: in software WebGL (headless browsers) their
// shaders take half a second to compile, and the page should open at once
renderer.shadowMap.enabled = false;
view.appendChild(renderer.domElement);

const scene = new THREE.Scene();
scene.background = new THREE.Color(0xeef1f5);
const camera = new THREE.PerspectiveCamera(40, 1, 0.01, 1000);
camera.up.set(0, 0, 1); // spacetime's world is z-up
const controls = new OrbitControls(camera, renderer.domElement);
controls.enableDamping = false;

scene.add(new THREE.HemisphereLight(0xffffff, 0x667788, 1.6));
const sun = new THREE.DirectionalLight(0xffffff, 1.8);
sun.castShadow = true;
sun.shadow.mapSize.set(1024, 1024);
scene.add(sun);
scene.add(sun.target);

const ext = data.extent; // [xmin ymin zmin xmax ymax zmax] over the whole motion
const centre = new THREE.Vector3((ext[0] + ext[3]) / 2, (ext[1] + ext[4]) / 2, (ext[2] + ext[5]) / 2);
const size = Math.max(ext[3] - ext[0], ext[4] - ext[1], ext[5] - ext[2], 0.2);

const floorSize = Math.max(4 * size, 2);
const floor = new THREE.Mesh(
  new THREE.PlaneGeometry(floorSize, floorSize),
  new THREE.MeshStandardMaterial({ color: 0xd8dde3, roughness: 0.95 }),
);
floor.position.set(centre.x, centre.y, data.floor);
floor.receiveShadow = true;
scene.add(floor);
const grid = new THREE.GridHelper(floorSize, Math.round(floorSize / gridStep(size)), 0x8a95a3, 0xb6bec8);
grid.rotation.x = Math.PI / 2; // GridHelper lies in x-z; ours is the x-y plane
grid.position.set(centre.x, centre.y, data.floor + 1e-4);
scene.add(grid);

// grounds above the floor (a take-off platform): a slab from the floor up to them, under the
// contact points that stand on them
for (const pf of data.platforms) {
  const m = 0.15 * size;
  const w = pf.hi[0] - pf.lo[0] + 2 * m;
  const d = Math.max(pf.hi[1] - pf.lo[1] + 2 * m, size);
  const hgt = pf.height - data.floor;
  const slab = new THREE.Mesh(
    new THREE.BoxGeometry(w, d, hgt),
    new THREE.MeshStandardMaterial({ color: 0xc3cad3, roughness: 0.9 }),
  );
  slab.position.set((pf.lo[0] + pf.hi[0]) / 2, (pf.lo[1] + pf.hi[1]) / 2, data.floor + hgt / 2);
  slab.receiveShadow = true;
  scene.add(slab);
}

function gridStep(s) {
  return s > 4 ? 1 : s > 1 ? 0.25 : 0.1;
}

function shapeGeometry(g) {
  const [a, b, c] = g.size;
  let geo;
  switch (g.type) {
    case "sphere":
      geo = new THREE.SphereGeometry(a, 24, 16);
      break;
    case "ellipsoid":
      geo = new THREE.SphereGeometry(1, 24, 16);
      geo.scale(a, b, c);
      break;
    case "capsule":
      geo = new THREE.CapsuleGeometry(a, 2 * b, 8, 16);
      geo.rotateX(Math.PI / 2); // three's capsules run along y, MuJoCo's along z
      break;
    case "cylinder":
      geo = new THREE.CylinderGeometry(a, a, 2 * b, 20);
      geo.rotateX(Math.PI / 2);
      break;
    case "box":
      geo = new THREE.BoxGeometry(2 * a, 2 * b, 2 * c);
      break;
    case "mesh":
      geo = new THREE.BufferGeometry();
      geo.setAttribute("position", new THREE.BufferAttribute(decode(g.vertices, Float32Array), 3));
      geo.setIndex(new THREE.BufferAttribute(decode(g.faces, Uint32Array), 1));
      geo.computeVertexNormals();
      break;
    default:
      throw new Error("unknown shape " + g.type);
  }
  return geo;
}

const bodyNodes = data.bodies.map((b) => {
  const node = new THREE.Group();
  node.name = b.name;
  for (const g of b.geoms) {
    const [r, gr, bl, al] = g.rgba;
    const mat = new THREE.MeshStandardMaterial({
      color: new THREE.Color(r, gr, bl),
      roughness: 0.6,
      metalness: 0.05,
      transparent: al < 1,
      opacity: al,
    });
    const mesh = new THREE.Mesh(shapeGeometry(g), mat);
    mesh.position.set(g.pos[0], g.pos[1], g.pos[2]);
    mesh.quaternion.set(g.quat[1], g.quat[2], g.quat[3], g.quat[0]);
    mesh.castShadow = true;
    node.add(mesh);
  }
  scene.add(node);
  return node;
});

// centre-of-mass path and marker
const comLine = new THREE.Line(new THREE.BufferGeometry(), new THREE.LineBasicMaterial({ color: 0xc0392b }));
comLine.geometry.setAttribute("position", new THREE.BufferAttribute(com, 3));
scene.add(comLine);
const comMarker = new THREE.Mesh(
  new THREE.SphereGeometry(0.012 * size + 0.005, 16, 12),
  new THREE.MeshBasicMaterial({ color: 0xc0392b }),
);
scene.add(comMarker);

// contact forces: arrows whose length is the force over the character's weight × forceScale
const forceScale = 0.5 * size;
const arrows = [];
function makeArrows() {
  while (arrows.length < C) {
    const a = new THREE.ArrowHelper(new THREE.Vector3(0, 0, 1), new THREE.Vector3(), 0.1, 0xe8590c);
    a.visible = false;
    scene.add(a);
    arrows.push(a);
  }
  for (let c = C; c < arrows.length; c++) arrows[c].visible = false;
}
makeArrows();

// ------------------------------------------------------------------ plots
const COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"];
let plots = [];
function makePlots() {
  document.getElementById("plots").replaceChildren();
  plots = data.series.map(makePlot);
}
function makePlot(s) {
  const box = document.createElement("div");
  box.className = "plot";
  const title = document.createElement("div");
  title.className = "ptitle";
  title.textContent = s.title;
  const legend = document.createElement("div");
  legend.className = "legend";
  s.names.forEach((n, i) => {
    const sp = document.createElement("span");
    sp.textContent = "\u25A0 " + n;
    sp.style.color = COLORS[i % COLORS.length];
    legend.appendChild(sp);
  });
  const canvas = document.createElement("canvas");
  box.append(title, canvas, legend);
  document.getElementById("plots").appendChild(box);
  const values = decode(s.data, Float32Array);
  let lo = Infinity;
  let hi = -Infinity;
  for (const v of values) {
    lo = Math.min(lo, v);
    hi = Math.max(hi, v);
  }
  if (!(hi > lo)) {
    lo -= 1;
    hi += 1;
  }
  canvas.addEventListener("pointerdown", (e) => seekFromPlot(e, canvas));
  return { s, canvas, values, lo, hi, n: s.names.length };
}
makePlots();

function seekFromPlot(e, canvas) {
  const r = canvas.getBoundingClientRect();
  const u = (e.clientX - r.left - PAD) / (r.width - 2 * PAD);
  setTime(data.t[0] + Math.min(1, Math.max(0, u)) * (data.t[F - 1] - data.t[0]));
  playing = false;
  updateButton();
}

const PAD = 34;
function drawPlot(p, frame) {
  const dpr = window.devicePixelRatio || 1;
  const w = p.canvas.clientWidth;
  const h = p.canvas.clientHeight;
  if (p.canvas.width !== Math.round(w * dpr)) {
    p.canvas.width = Math.round(w * dpr);
    p.canvas.height = Math.round(h * dpr);
  }
  const g = p.canvas.getContext("2d");
  g.setTransform(dpr, 0, 0, dpr, 0, 0);
  g.clearRect(0, 0, w, h);
  const t0 = data.t[0];
  const t1 = data.t[F - 1] > t0 ? data.t[F - 1] : t0 + 1;
  const X = (t) => PAD + ((t - t0) / (t1 - t0)) * (w - 2 * PAD);
  const Y = (v) => 6 + (1 - (v - p.lo) / (p.hi - p.lo)) * (h - 20);
  g.strokeStyle = "#c9ced6";
  g.lineWidth = 1;
  g.beginPath();
  g.moveTo(PAD, Y(0));
  g.lineTo(w - PAD, Y(0));
  g.stroke();
  g.fillStyle = "#555";
  g.font = "10px sans-serif";
  g.fillText(p.hi.toPrecision(3), 2, 12);
  g.fillText(p.lo.toPrecision(3), 2, h - 14);
  g.fillText(t0.toFixed(2) + " s", PAD, h - 2);
  g.fillText(t1.toFixed(2) + " s", w - PAD - 30, h - 2);
  for (let j = 0; j < p.n; j++) {
    g.strokeStyle = COLORS[j % COLORS.length];
    g.lineWidth = 1.3;
    g.beginPath();
    for (let k = 0; k < F; k++) {
      const x = X(data.t[k]);
      const y = Y(p.values[k * p.n + j]);
      if (k === 0) g.moveTo(x, y);
      else g.lineTo(x, y);
    }
    g.stroke();
  }
  g.strokeStyle = "#111";
  g.lineWidth = 1.5;
  g.beginPath();
  g.moveTo(X(data.t[frame]), 2);
  g.lineTo(X(data.t[frame]), h - 12);
  g.stroke();
}

// ------------------------------------------------------------------ playback
const scrub = document.getElementById("scrub");
scrub.max = String(F - 1);

// a new motion of the same character (the editor's re-solve): its arrays, paths and plots
// replace the old ones; the time shown stays where it was
function setMotion(next) {
  data = next;
  F = data.t.length;
  pose = decode(data.pose, Float32Array);
  com = decode(data.com, Float32Array);
  C = data.contacts.names.length;
  cpoint = decode(data.contacts.point, Float32Array);
  cforce = decode(data.contacts.force, Float32Array);
  comLine.geometry.dispose();
  comLine.geometry = new THREE.BufferGeometry();
  comLine.geometry.setAttribute("position", new THREE.BufferAttribute(com, 3));
  makeArrows();
  makePlots();
  scrub.max = String(F - 1);
  simTime = Math.min(Math.max(simTime, data.t[0]), data.t[F - 1]);
  showFrame(frameAt(simTime));
}
const playBtn = document.getElementById("play");
const speedSel = document.getElementById("speed");
const clock = document.getElementById("clock");
let playing = true;
let simTime = data.t[0];
let frame = 0;

function frameAt(t) {
  let lo = 0;
  let hi = F - 1;
  while (lo < hi) {
    const mid = (lo + hi + 1) >> 1;
    if (data.t[mid] <= t + 1e-12) lo = mid;
    else hi = mid - 1;
  }
  return lo;
}

const _dir = new THREE.Vector3();
const _org = new THREE.Vector3();
function showFrame(k) {
  frame = k;
  for (let b = 0; b < NB; b++) {
    const o = (k * NB + b) * 7;
    bodyNodes[b].position.set(pose[o], pose[o + 1], pose[o + 2]);
    bodyNodes[b].quaternion.set(pose[o + 4], pose[o + 5], pose[o + 6], pose[o + 3]);
  }
  comMarker.position.set(com[3 * k], com[3 * k + 1], com[3 * k + 2]);
  for (let c = 0; c < C; c++) {
    const o = (k * C + c) * 3;
    _dir.set(cforce[o], cforce[o + 1], cforce[o + 2]);
    const len = (_dir.length() / data.weight) * forceScale;
    arrows[c].visible = len > 1e-3 * size;
    if (arrows[c].visible) {
      _org.set(cpoint[o], cpoint[o + 1], cpoint[o + 2]);
      arrows[c].position.copy(_org);
      arrows[c].setDirection(_dir.normalize());
      arrows[c].setLength(len, Math.min(0.25 * len, 0.06 * size), Math.min(0.12 * len, 0.03 * size));
    }
  }
  scrub.value = String(k);
  clock.textContent = data.t[k].toFixed(3) + " s / " + data.t[F - 1].toFixed(3) + " s";
  for (const p of plots) drawPlot(p, k);
  for (const fn of frameHooks) fn(k);
  render();
}
const frameHooks = []; // the editor's: its handles follow the frame shown

function setTime(t) {
  simTime = t;
  showFrame(frameAt(t));
}

function updateButton() {
  playBtn.textContent = playing ? "\u275A\u275A pause" : "\u25B6 play";
}

playBtn.addEventListener("click", () => {
  playing = !playing;
  if (playing && frame === F - 1) simTime = data.t[0];
  updateButton();
});
scrub.addEventListener("input", () => {
  playing = false;
  updateButton();
  simTime = data.t[Number(scrub.value)];
  showFrame(Number(scrub.value));
});
window.addEventListener("keydown", (e) => {
  if (e.key === " ") {
    playBtn.click();
    e.preventDefault();
  }
});

// a page that holds this one in a frame (a sweep's gallery) plays, pauses and seeks it:
// postMessage({ spacetime: "play" | "pause" }) or ({ spacetime: "time", t: seconds })
window.addEventListener("message", (e) => {
  const m = e.data;
  if (!m || typeof m !== "object" || typeof m.spacetime !== "string") return;
  if (m.spacetime === "play" || m.spacetime === "pause") {
    playing = m.spacetime === "play";
    if (playing && frame === F - 1) simTime = data.t[0];
    updateButton();
  } else if (m.spacetime === "time" && Number.isFinite(Number(m.t))) {
    setTime(Math.max(data.t[0], Math.min(data.t[F - 1], data.t[0] + Number(m.t))));
  }
});

function render() {
  renderer.render(scene, camera);
}

function resize() {
  const w = view.clientWidth;
  const h = view.clientHeight;
  renderer.setSize(w, h, false);
  renderer.domElement.style.width = w + "px";
  renderer.domElement.style.height = h + "px";
  camera.aspect = w / Math.max(h, 1);
  camera.updateProjectionMatrix();
  showFrame(frame);
}

// camera from the side (−y), a little above: planar characters move in the x-z plane
const dist = 1.7 * size + 0.4;
camera.position.set(centre.x + 0.2 * dist, centre.y - dist, centre.z + 0.25 * dist);
controls.target.copy(centre);
controls.update();
controls.addEventListener("change", render);
sun.position.set(centre.x + size, centre.y - size, centre.z + 3 * size + 1);
sun.target.position.copy(centre);
const sc = sun.shadow.camera;
sc.left = sc.bottom = -2 * size - 0.5;
sc.right = sc.top = 2 * size + 0.5;
sc.updateProjectionMatrix();

window.addEventListener("resize", resize);
// the view's own size changes too (the editor's panels fill in after it is drawn)
if (window.ResizeObserver) new ResizeObserver(() => resize()).observe(view);
resize();
updateButton();

let last = performance.now();
function tick(now) {
  const dt = Math.min((now - last) / 1000, 0.1);
  last = now;
  if (playing && F > 1) {
    simTime += dt * Number(speedSel.value);
    if (simTime > data.t[F - 1]) simTime = data.t[0];
    const k = frameAt(simTime);
    if (k !== frame) showFrame(k);
  }
  requestAnimationFrame(tick);
}
requestAnimationFrame(tick);
setTimeout(() => {
  renderer.shadowMap.enabled = true;
  scene.traverse((o) => {
    if (o.material) o.material.needsUpdate = true;
  });
  render();
  window.spacetime.shadows = true;
}, 50);

// a small hook for scripts and tests: window.spacetime.frame(k) shows sample k
window.spacetime = {
  frames: F,
  frame: (k) => setTime(data.t[Math.max(0, Math.min(F - 1, k))]),
  frameNow: () => frame,
  playing: () => playing,
  time: () => simTime,
  ready: true,
  readyMs: performance.now(), // milliseconds from navigation to the first drawn frame
  scriptMs: T_START,
  shadows: false,
};

return {
  THREE,
  scene,
  camera,
  renderer,
  controls,
  size,
  render,
  setMotion: (d) => {
    setMotion(d);
    window.spacetime.frames = F;
  },
  data: () => data,
  frame: () => frame,
  setTime,
  pause: () => {
    playing = false;
    updateButton();
  },
  frameHooks,
};
}

const inline = document.getElementById("motion");
if (inline) boot(JSON.parse(inline.textContent));
else runEditor(boot);

// The replay viewer that `zoo replay --out episode.html` inlines. It reads the episodes from the
// page's <script id="zoo-replay-data" type="application/json"> (written by src/replay/html.rs:
// meshes from zoo's own tessellation, quantised per-frame poses, reward terms, contacts) and plays
// them with three.js: OrbitControls, a clock, the parts' poses set per frame (the shape of three.js'
// examples/webgl_animation_keyframes.html, with zoo's data in place of a glTF).
//
// Frames where fingertips touch the object light the object up and get an orange mark above the
// timeline; frames where arm links touch something get a red one.
//
// URL parameters (for links and the browser tests): episode=E, frame=K, eye=x,y,z, target=x,y,z,
// fov=DEG, ui=0 (hide the controls), plain=1 (flat magenta background, no ground, no shadows: for
// silhouette comparisons), hide=table (hide parts of a kind: table, arm, hand, object).

import * as THREE from 'three';
import { OrbitControls } from 'three/examples/jsm/controls/OrbitControls.js';

const data = JSON.parse(document.getElementById('zoo-replay-data').textContent);
const params = new URLSearchParams(location.search);
const num = (name, fallback) => (params.has(name) ? Number(params.get(name)) : fallback);
const vec = (name, fallback) => (params.has(name) ? params.get(name).split(',').map(Number) : fallback);
const plain = params.get('plain') === '1';
const hidden = new Set((params.get('hide') || '').split(',').filter(Boolean));

// --- data -------------------------------------------------------------------------------------
function bytes(b64) {
  const s = atob(b64);
  const out = new Uint8Array(s.length);
  for (let i = 0; i < s.length; i++) out[i] = s.charCodeAt(i);
  return out.buffer;
}

const geometries = data.meshes.map((m) => {
  const g = new THREE.BufferGeometry();
  g.setAttribute('position', new THREE.BufferAttribute(new Float32Array(bytes(m.positions)), 3));
  g.setAttribute('normal', new THREE.BufferAttribute(new Float32Array(bytes(m.normals)), 3));
  g.setIndex(new THREE.BufferAttribute(new Uint16Array(bytes(m.indices)), 1));
  return g;
});

const materials = new Map();
function material(rgb) {
  const key = rgb.join(',');
  if (!materials.has(key)) {
    const c = new THREE.Color().setRGB(rgb[0] / 255, rgb[1] / 255, rgb[2] / 255, THREE.SRGBColorSpace);
    materials.set(key, new THREE.MeshLambertMaterial({ color: c, side: THREE.DoubleSide }));
  }
  return materials.get(key);
}

// Poses: int16 triples (position / scale) then int16 quaternions (x, y, z, w) * 32767, 7 per part.
const episodes = data.episodes.map((e) => ({
  ...e,
  q: new Int16Array(bytes(e.poses)),
  contactAt: new Map(e.contacts.map((c) => [c[0], c.slice(1)])),
}));

// --- scene ------------------------------------------------------------------------------------
const renderer = new THREE.WebGLRenderer({ antialias: true });
renderer.setPixelRatio(window.devicePixelRatio);
// Shadows come on after the first frame: their shaders and map cost more than the rest of the
// first frame together under a software renderer, and the scene is worth seeing before them.
renderer.shadowMap.enabled = false;
renderer.shadowMap.type = THREE.PCFShadowMap;
document.getElementById('view').appendChild(renderer.domElement);

const scene = new THREE.Scene();
scene.background = new THREE.Color(plain ? 0xff00ff : 0xc8d8ea);
if (!plain) scene.fog = new THREE.Fog(0xdee6ee, 8, 45);
// zoo's rasteriser: ambient 0.32 (+0.10 facing up) and Lambert 0.68 from one directional light.
scene.add(new THREE.HemisphereLight(0xffffff, 0x9a9a9a, 1.3));
const sun = new THREE.DirectionalLight(0xffffff, 2.2);
sun.position.set(0.15, -0.55, 1.0).multiplyScalar(4);
sun.target.position.set(0, 0, 1);
sun.castShadow = !plain;
sun.shadow.mapSize.set(1024, 1024);
Object.assign(sun.shadow.camera, { left: -1.5, right: 1.5, top: 1.5, bottom: -1.5, near: 0.5, far: 8 });
sun.shadow.bias = -0.0005;
sun.shadow.normalBias = 0.01;
scene.add(sun, sun.target);

let ground = null;
if (!plain) {
  // A checkered ground at z = 0 (0.5 m tiles), like zoo's frames.
  const c = document.createElement('canvas');
  c.width = c.height = 2;
  const g = c.getContext('2d');
  g.fillStyle = '#c8c8c4'; g.fillRect(0, 0, 2, 2);
  g.fillStyle = '#b8b8b4'; g.fillRect(0, 0, 1, 1); g.fillRect(1, 1, 1, 1);
  const tex = new THREE.CanvasTexture(c);
  tex.magFilter = THREE.NearestFilter;
  tex.wrapS = tex.wrapT = THREE.RepeatWrapping;
  tex.repeat.set(80, 80);
  tex.colorSpace = THREE.SRGBColorSpace;
  ground = new THREE.Mesh(new THREE.PlaneGeometry(80, 80), new THREE.MeshLambertMaterial({ map: tex }));
  ground.receiveShadow = true;
  scene.add(ground);
}

const cam = data.camera;
const camera = new THREE.PerspectiveCamera(num('fov', cam.fov), 1, 0.01, 100);
camera.up.set(0, 0, 1);
camera.position.fromArray(vec('eye', cam.eye));
const controls = new OrbitControls(camera, renderer.domElement);
controls.target.fromArray(vec('target', cam.target));
controls.update();
controls.addEventListener('change', () => draw());

// --- episode state ----------------------------------------------------------------------------
const state = { episode: -1, frame: 0, playing: false, speed: 1, clock: 0 };
let root = null;
let meshes = [];

function setEpisode(i) {
  i = Math.max(0, Math.min(episodes.length - 1, i | 0));
  if (root) scene.remove(root);
  root = new THREE.Group();
  const e = episodes[i];
  meshes = e.parts.map((p) => {
    // The object gets its own material, lit up on frames where fingertips touch it.
    const mat = p.kind === 'object' ? material(p.color).clone() : material(p.color);
    const m = new THREE.Mesh(geometries[p.mesh], mat);
    m.castShadow = m.receiveShadow = !plain;
    m.visible = !hidden.has(p.kind);
    m.name = p.name;
    root.add(m);
    return m;
  });
  scene.add(root);
  state.episode = i;
  ui.episode.value = String(i);
  ui.timeline.max = String(e.frames - 1);
  drawPlot();
  setFrame(0);
}

function setFrame(k) {
  const e = episodes[state.episode];
  k = Math.max(0, Math.min(e.frames - 1, k | 0));
  state.frame = k;
  const n = e.parts.length;
  for (let p = 0; p < n; p++) {
    const o = 7 * (k * n + p);
    const s = e.poseScale;
    meshes[p].position.set(e.q[o] * s, e.q[o + 1] * s, e.q[o + 2] * s);
    meshes[p].quaternion.set(e.q[o + 3], e.q[o + 4], e.q[o + 5], e.q[o + 6]).normalize();
  }
  ui.timeline.value = String(k);
  const c = e.contactAt.get(k);
  const held = c && (c[0] || c[1]);
  e.parts.forEach((p, i) => { if (p.kind === 'object') meshes[i].material.emissive.setHex(held ? 0x884400 : 0); });
  const touch = c
    ? ['left tips', 'right tips', 'left arm', 'right arm']
        .map((who, j) => (c[j] ? `${who} ${c[j]}` : null))
        .filter(Boolean)
        .join(', ')
    : 'none';
  ui.status.textContent = `frame ${k} / ${e.frames - 1} · ${(k * data.dt).toFixed(2)} s · contact: ${touch}`;
  drawCursor();
  draw();
}

function draw() {
  renderer.render(scene, camera);
}

// --- controls ---------------------------------------------------------------------------------
const ui = Object.fromEntries(
  ['episode', 'play', 'back', 'forward', 'timeline', 'speed', 'status', 'plot', 'marks', 'legend', 'summary', 'panel']
    .map((id) => [id, document.getElementById(id)]),
);
episodes.forEach((e, i) => {
  const o = document.createElement('option');
  o.value = String(i);
  o.textContent = `episode ${i + 1}: seed ${e.seed}, ${e.object}, ${e.frames - 1} steps, ${e.success ? 'success' : e.end}`;
  ui.episode.appendChild(o);
});
ui.episode.addEventListener('change', () => setEpisode(Number(ui.episode.value)));
ui.play.addEventListener('click', () => (state.playing ? pause() : play()));
ui.back.addEventListener('click', () => { pause(); setFrame(state.frame - 1); });
ui.forward.addEventListener('click', () => { pause(); setFrame(state.frame + 1); });
ui.timeline.addEventListener('input', () => { pause(); setFrame(Number(ui.timeline.value)); });
ui.speed.addEventListener('change', () => { state.speed = Number(ui.speed.value); });
window.addEventListener('keydown', (ev) => {
  if (ev.key === ' ') { ev.preventDefault(); state.playing ? pause() : play(); }
  if (ev.key === 'ArrowLeft') { pause(); setFrame(state.frame - 1); }
  if (ev.key === 'ArrowRight') { pause(); setFrame(state.frame + 1); }
});
if (params.get('ui') === '0') ui.panel.style.display = 'none';

function play() {
  const e = episodes[state.episode];
  if (state.frame >= e.frames - 1) setFrame(0);
  state.playing = true;
  state.clock = state.frame * data.dt;
  last = performance.now();
  ui.play.textContent = '❚❚ pause';
}

function pause() {
  state.playing = false;
  ui.play.textContent = '▶ play';
}

// --- the reward plot and contact marks -----------------------------------------------------------
const COLORS = ['#1f77b4', '#ff7f0e', '#2ca02c', '#d62728', '#9467bd', '#8c564b', '#e377c2', '#7f7f7f', '#bcbd22', '#17becf'];

function drawPlot() {
  const e = episodes[state.episode];
  const cv = ui.plot;
  const g = cv.getContext('2d');
  const w = (cv.width = cv.clientWidth * devicePixelRatio);
  const h = (cv.height = cv.clientHeight * devicePixelRatio);
  g.clearRect(0, 0, w, h);
  let lo = Infinity, hi = -Infinity;
  for (const t of e.terms) for (const v of t.values) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
  if (!(hi > lo)) { lo -= 1; hi += 1; }
  const x = (k) => (k / Math.max(1, e.frames - 1)) * w;
  const y = (v) => h - ((v - lo) / (hi - lo)) * (h - 4) - 2;
  g.strokeStyle = '#bbb';
  g.beginPath(); g.moveTo(0, y(0)); g.lineTo(w, y(0)); g.stroke();
  e.terms.forEach((t, j) => {
    g.strokeStyle = COLORS[j % COLORS.length];
    g.lineWidth = devicePixelRatio;
    g.beginPath();
    t.values.forEach((v, i) => (i ? g.lineTo(x(i + 1), y(v)) : g.moveTo(x(i + 1), y(v))));
    g.stroke();
  });
  ui.legend.innerHTML = '';
  e.terms.forEach((t, j) => {
    const s = document.createElement('span');
    const sum = t.values.reduce((a, b) => a + b, 0);
    s.innerHTML = `<i style="background:${COLORS[j % COLORS.length]}"></i>${t.name.replace('reward/', '')} ${sum.toFixed(2)}`;
    ui.legend.appendChild(s);
  });
  ui.summary.textContent = `${data.label} · ${e.object} · seed ${e.seed} · ${e.success ? 'success' : e.end} · per-step reward terms in [${lo.toFixed(2)}, ${hi.toFixed(2)}], sums in the legend`;
  drawCursor();
}

function drawCursor() {
  const e = episodes[state.episode];
  const cv = ui.marks;
  const g = cv.getContext('2d');
  const w = (cv.width = cv.clientWidth * devicePixelRatio);
  const h = (cv.height = cv.clientHeight * devicePixelRatio);
  g.clearRect(0, 0, w, h);
  const x = (k) => (k / Math.max(1, e.frames - 1)) * w;
  for (const [k, c] of e.contactAt) {
    if (c[0] || c[1]) { g.fillStyle = '#ff8c00'; g.fillRect(x(k) - 1, 0, 2 * devicePixelRatio, h / 2); }
    if (c[2] || c[3]) { g.fillStyle = '#d62728'; g.fillRect(x(k) - 1, h / 2, 2 * devicePixelRatio, h / 2); }
  }
  g.fillStyle = '#000';
  g.fillRect(x(state.frame) - devicePixelRatio / 2, 0, devicePixelRatio, h);
}

// --- loop -------------------------------------------------------------------------------------
function resize() {
  const view = document.getElementById('view');
  const w = view.clientWidth, h = view.clientHeight;
  renderer.setSize(w, h);
  camera.aspect = w / h;
  camera.updateProjectionMatrix();
  drawPlot();
  draw();
}
window.addEventListener('resize', resize);

let last = performance.now();
function tick(now) {
  if (state.playing) {
    const e = episodes[state.episode];
    state.clock += ((now - last) / 1000) * state.speed;
    const k = Math.floor(state.clock / data.dt);
    if (k >= e.frames - 1) { setFrame(e.frames - 1); pause(); } else if (k !== state.frame) setFrame(k);
  }
  last = now;
  requestAnimationFrame(tick);
}

setEpisode(num('episode', 0));
resize();
setFrame(num('frame', 0));
const firstFrameMs = performance.now();
requestAnimationFrame(() => {
  if (!plain) {
    renderer.shadowMap.enabled = true;
    materials.forEach((m) => { m.needsUpdate = true; });
    ground.material.needsUpdate = true;
    draw();
  }
  window.zooReplay.shadowsMs = performance.now();
  requestAnimationFrame(tick);
});

// For scripts and the browser tests: the state, and the same actions as the controls.
// readyMs: from the start of navigation to the first frame drawn (shadowsMs: to the first with
// shadows, set a frame later).
window.zooReplay = { state, episodes: episodes.length, setEpisode, setFrame, play, pause, ready: true, readyMs: firstFrameMs, shadowsMs: null };

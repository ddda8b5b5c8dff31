// clothtool serve: the page. Connects to the server's WebSocket, draws the state frames
// it streams (docs/serve.md), and sends controller input from the mouse (desktop mode)
// or a WebXR headset (xr.js).

import { Renderer, Mesh, vertexNormals } from './gl.js';
import * as M from './math.js';
import { enterXR, xrSupported } from './xr.js';

const params = new URLSearchParams(location.search);
const token = params.get('token');
const $ = (id) => document.getElementById(id);

// Everything the page knows; also read by the browser tests (window.__clothtool).
const state = {
  connected: false, hello: null, role: 'watch', status: {}, flags: 0, step: 0, inputSeq: 0,
  positions: null, normals: null, controllers: [null, null], holders: new Array(8).fill(0),
  grasp: Array.from({ length: 8 }, () => [0, 0, 0]), frames: 0,
  verdicts: [], saved: [], errors: [], xr: false,
};

const canvas = $('view');
const renderer = new Renderer(canvas);
const gl = renderer.gl;
let cloth = null;
let tris = null;

// ---------------------------------------------------------------------------------------
// Connection
// ---------------------------------------------------------------------------------------

const wsUrl = `${location.protocol === 'https:' ? 'wss' : 'ws'}://${location.host}/ws?` +
  new URLSearchParams({ ...(token ? { token } : {}), ...(params.has('watch') ? { watch: '1' } : {}) });
const ws = new WebSocket(wsUrl);
ws.binaryType = 'arraybuffer';
ws.onopen = () => { state.connected = true; $('connection').textContent = 'connected'; };
ws.onclose = () => { state.connected = false; $('connection').textContent = 'disconnected (reload to reconnect)'; };
ws.onmessage = (ev) => {
  if (typeof ev.data === 'string') onText(JSON.parse(ev.data));
  else onState(ev.data);
};

function send(msg) {
  if (ws.readyState === WebSocket.OPEN) ws.send(JSON.stringify(msg));
}

function onText(m) {
  switch (m.type) {
    case 'hello': onHello(m); break;
    case 'role': setRole(m.role); break;
    case 'status': state.status = m; showStatus(); break;
    case 'verdict': state.verdicts.push(m); showVerdict(m); break;
    case 'saved': state.saved.push(m); $('file').textContent = `saved ${m.files.map((f) => f.split('/').pop()).join(', ')} (${m.frames} frames${m.complete ? '' : ', incomplete'})`; break;
    case 'error': state.errors.push(m); $('error').textContent = `${m.code}: ${m.msg}`; break;
    default: break;
  }
}

function onHello(m) {
  state.hello = m;
  setRole(m.role);
  tris = new Uint32Array(m.triangles.flat());
  const n = m.particles;
  state.positions = new Float32Array(3 * n);
  state.normals = new Float32Array(3 * n);
  const idx = n > 65535 ? tris : new Uint16Array(tris);
  cloth = new Mesh(gl, state.positions, state.normals, idx, true);
  const sel = $('sequence');
  for (const s of m.sequences) {
    const o = document.createElement('option');
    o.value = String(s.number);
    o.textContent = `${String(s.number).padStart(2, '0')} ${s.code}: ${s.path.join(' → ')}`;
    sel.appendChild(o);
  }
  const [hx, hy] = m.table;
  rest = [[-0.5 * hx, -hy - 0.1, 0.25], [0.5 * hx, -hy - 0.1, 0.25]];
  for (let h = 0; h < 2; h++) { hands[h].pos = rest[h].slice(); hands[h].target = rest[h].slice(); }
}

function setRole(role) {
  state.role = role;
  $('role').textContent = role === 'control' ? 'you control the session' : 'watching (another page controls the session)';
  $('control').hidden = role === 'control';
  for (const id of ['record', 'reset', 'randomize', 'sequence']) $(id).disabled = role !== 'control';
}

function onState(buf) {
  const dv = new DataView(buf);
  const n = dv.getUint32(4, true);
  state.flags = dv.getUint32(8, true);
  state.inputSeq = dv.getUint32(12, true);
  state.step = Number(dv.getBigUint64(16, true));
  if (!state.positions || state.positions.length !== 3 * n) return;
  state.positions.set(new Float32Array(buf, 24, 3 * n));
  let o = 24 + 12 * n;
  for (let h = 0; h < 2; h++, o += 36) {
    const f = new Float32Array(buf, o, 8);
    state.controllers[h] = { pos: [f[0], f[1], f[2]], rot: [f[3], f[4], f[5], f[6]], trigger: f[7], flags: dv.getUint32(o + 32, true) };
  }
  for (let g = 0; g < 8; g++, o += 16) {
    const f = new Float32Array(buf, o, 3);
    state.grasp[g] = [f[0], f[1], f[2]];
    state.holders[g] = dv.getUint32(o + 12, true);
  }
  state.frames++;
}

// ---------------------------------------------------------------------------------------
// Panel
// ---------------------------------------------------------------------------------------

$('record').onclick = () => send({ type: 'record', on: !state.status.recording });
$('reset').onclick = () => send({ type: 'reset' });
$('randomize').onclick = () => send({ type: 'randomize' });
$('control').onclick = () => send({ type: 'control' });
$('sequence').onchange = (e) => send({ type: 'sequence', number: e.target.value ? Number(e.target.value) : null });

function currentSequence() {
  const n = state.status.sequence;
  return n && state.hello ? state.hello.sequences[n - 1] : null;
}

function showStatus() {
  const s = state.status;
  const rec = $('record');
  rec.textContent = s.recording ? 'Stop recording' : 'Start recording';
  rec.classList.toggle('on', !!s.recording);
  if (String(s.sequence ?? '') !== $('sequence').value) $('sequence').value = String(s.sequence ?? '');
  const seq = currentSequence();
  const k = s.manipulations || 0;
  if (!seq) $('next').textContent = 'free demonstration';
  else if (k < seq.grasps.length) {
    const code = seq.code.split('_')[k];
    $('next').innerHTML = `next: make <b>${seq.path[k + 1]}</b> with <b>${seq.grasps[k]}</b> (${code}), manipulation ${k + 1} of ${seq.grasps.length}`;
  } else $('next').textContent = 'sequence complete: stop recording';
  if (s.recording) $('file').textContent = `recording ${s.file} (${s.frames} frames)`;
}

function showVerdict(m) {
  const box = $('verdict');
  box.innerHTML = '';
  const checks = Array.isArray(m.checks) ? m.checks : [];
  if (!Array.isArray(m.checks)) box.textContent = JSON.stringify(m.checks);
  for (const c of checks) {
    const div = document.createElement('div');
    const mm = c.measured;
    const verdict = c.reached === true ? 'reached' : c.reached === false ? 'missed' : 'measured';
    div.className = c.reached === true ? 'ok' : c.reached === false ? 'miss' : '';
    div.textContent = `${c.intended ?? '-'}: ${verdict} (footprint ${mm.footprint.toFixed(2)}, ${mm.outline_vertices} corners, ${mm.max_layers} layers) ${c.note}`;
    box.appendChild(div);
  }
  // `serve --model`: the trained model's label of the cloth now.
  if (m.model) {
    const div = document.createElement('div');
    div.className = 'model';
    div.textContent = `model: ${m.model.label} (${(100 * m.model.probability).toFixed(0)} %, ${m.model.repr})`;
    box.appendChild(div);
  }
}

// ---------------------------------------------------------------------------------------
// Camera
// ---------------------------------------------------------------------------------------

const camera = { yaw: -Math.PI / 2, pitch: 0.9, dist: 1.2, target: [0, 0, 0] };
let viewProj = null;
let eye = [0, 0, 1];

function updateCamera() {
  const w = canvas.clientWidth, h = canvas.clientHeight;
  if (canvas.width !== w * devicePixelRatio || canvas.height !== h * devicePixelRatio) {
    canvas.width = w * devicePixelRatio;
    canvas.height = h * devicePixelRatio;
  }
  const c = Math.cos(camera.pitch);
  eye = M.add(camera.target, M.scale([c * Math.cos(camera.yaw), c * Math.sin(camera.yaw), Math.sin(camera.pitch)], camera.dist));
  viewProj = M.multiply(M.perspective(0.8, w / h, 0.02, 20), M.lookAt(eye, camera.target, [0, 0, 1]));
}

// A world point to CSS pixels.
function screenOfWorld(p) {
  const q = M.transformPoint(viewProj, p);
  return [(q[0] * 0.5 + 0.5) * canvas.clientWidth, (0.5 - q[1] * 0.5) * canvas.clientHeight];
}

// The mouse ray's point at height z.
function rayAtHeight(x, y, z) {
  const inv = M.invert(viewProj);
  const nx = (x / canvas.clientWidth) * 2 - 1, ny = 1 - (y / canvas.clientHeight) * 2;
  const a = M.transformPoint(inv, [nx, ny, -1]), b = M.transformPoint(inv, [nx, ny, 1]);
  const d = M.sub(b, a);
  if (Math.abs(d[2]) < 1e-9) return null;
  const t = (z - a[2]) / d[2];
  return t > 0 ? M.add(a, M.scale(d, t)) : null;
}

// ---------------------------------------------------------------------------------------
// Desktop hands
// ---------------------------------------------------------------------------------------

const SPEED = 0.6; // m/s: the hand follows the mouse at most this fast
const LIFT = 0.04; // m above the point's height when pinched
let rest = [[-0.3, -0.5, 0.25], [0.3, -0.5, 0.25]];
const hands = [0, 1].map(() => ({ mode: 'idle', pos: [0, -0.5, 0.25], target: [0, -0.5, 0.25], trigger: 0, gp: -1, lift: LIFT, baseZ: 0, since: 0 }));
let drag = null; // { kind: 'hand', hand, carry } or { kind: 'orbit', x, y }
const mouse = { x: 0, y: 0 };
const keys = { space: false };
let seq = 0;

function pick(x, y) {
  let best = -1, bestD = 24;
  for (let g = 0; g < 8; g++) {
    const [sx, sy] = screenOfWorld(state.grasp[g]);
    const d = Math.hypot(sx - x, sy - y);
    if (d < bestD) { best = g; bestD = d; }
  }
  return best;
}

canvas.addEventListener('contextmenu', (e) => e.preventDefault());
canvas.addEventListener('pointerdown', (e) => {
  mouse.x = e.offsetX; mouse.y = e.offsetY;
  const g = e.button === 0 && state.role === 'control' ? pick(e.offsetX, e.offsetY) : -1;
  if (g >= 0) {
    const pinnedHere = hands.findIndex((h) => h.mode === 'pinned' && h.gp === g);
    if (pinnedHere >= 0 && !e.shiftKey) { letGo(hands[pinnedHere]); return; }
    const h = e.shiftKey ? 1 : 0;
    const other = 1 - h;
    Object.assign(hands[h], { mode: 'approach', gp: g, lift: LIFT, since: performance.now() });
    const carry = e.ctrlKey && ['held', 'pinned'].includes(hands[other].mode) ? other : null;
    drag = { kind: 'hand', hand: h, carry };
  } else drag = { kind: 'orbit', x: e.offsetX, y: e.offsetY };
  canvas.setPointerCapture(e.pointerId);
});
canvas.addEventListener('pointermove', (e) => {
  if (drag && drag.kind === 'orbit') {
    camera.yaw -= (e.offsetX - drag.x) * 0.008;
    camera.pitch = Math.min(1.5, Math.max(0.05, camera.pitch + (e.offsetY - drag.y) * 0.008));
    drag.x = e.offsetX; drag.y = e.offsetY;
  }
  mouse.x = e.offsetX; mouse.y = e.offsetY;
});
canvas.addEventListener('pointerup', () => {
  if (drag && drag.kind === 'hand') {
    const h = hands[drag.hand];
    if (keys.space && ['held', 'closing'].includes(h.mode)) h.mode = 'pinned';
    else letGo(h);
  }
  drag = null;
});
canvas.addEventListener('wheel', (e) => {
  e.preventDefault();
  if (drag && drag.kind === 'hand') {
    const h = hands[drag.hand];
    h.lift = Math.min(0.4, Math.max(0.005, h.lift - Math.sign(e.deltaY) * 0.01));
  } else camera.dist = Math.min(5, Math.max(0.3, camera.dist * (1 + Math.sign(e.deltaY) * 0.1)));
}, { passive: false });
addEventListener('keydown', (e) => { if (e.code === 'Space') { keys.space = true; e.preventDefault(); } });
addEventListener('keyup', (e) => { if (e.code === 'Space') keys.space = false; });

function letGo(h) {
  if (h.mode === 'idle') return;
  Object.assign(h, { mode: 'release', since: performance.now() });
}

function moveToward(p, target, maxStep) {
  const d = M.sub(target, p), l = M.length(d);
  return l <= maxStep ? target.slice() : M.add(p, M.scale(d, maxStep / l));
}

function updateHands(dt) {
  const now = performance.now();
  for (let i = 0; i < 2; i++) {
    const h = hands[i];
    const prevTarget = h.target.slice();
    switch (h.mode) {
      case 'idle': h.target = rest[i].slice(); h.trigger = 0; break;
      case 'approach': {
        h.target = state.grasp[h.gp].slice();
        h.trigger = 0;
        if (M.length(M.sub(h.pos, h.target)) < 0.003) Object.assign(h, { mode: 'closing', baseZ: h.target[2], since: now });
        break;
      }
      case 'closing': {
        // Close the trigger on the point and stay there a moment, so the solver pinches
        // before the hand moves off, however slowly the page runs.
        h.trigger = 1;
        if (now - h.since > 100) h.mode = 'held';
        break;
      }
      case 'held': {
        h.trigger = 1;
        if (drag && drag.kind === 'hand' && drag.hand === i) {
          // Under the cursor on the table plane through the point, lifted by `lift`.
          const p = rayAtHeight(mouse.x, mouse.y, h.baseZ);
          if (p) h.target = [p[0], p[1], h.baseZ + h.lift];
        }
        break;
      }
      case 'pinned': h.trigger = 1; break;
      case 'release': {
        h.trigger = 0;
        const t = now - h.since;
        if (t > 300 && !h.retracted) { h.target = M.add(h.pos, [0, 0, 0.08]); h.retracted = true; }
        if (t > 900) { h.mode = 'idle'; h.retracted = false; }
        break;
      }
      default: break;
    }
    if (drag && drag.kind === 'hand' && drag.hand === i && drag.carry !== null && h.mode === 'held') {
      const o = hands[drag.carry];
      o.target = M.add(o.target, M.sub(h.target, prevTarget));
    }
  }
  for (const h of hands) h.pos = moveToward(h.pos, h.target, SPEED * dt);
}

function sendHands(list) {
  if (state.role !== 'control') return;
  seq = (seq + 1) >>> 0;
  send({ type: 'input', seq, hands: list });
}

function desktopInput() {
  return hands.map((h) => ({ pos: h.pos, rot: [0, 0, 0, 1], trigger: h.trigger, tracked: true }));
}

// ---------------------------------------------------------------------------------------
// Drawing
// ---------------------------------------------------------------------------------------

const COLORS = {
  table: [0.62, 0.47, 0.33], clothFront: [0.22, 0.46, 0.82], clothBack: [0.93, 0.58, 0.22],
  corner: [0.98, 0.85, 0.2], middle: [0.7, 0.35, 0.85], held: [0.85, 0.1, 0.1],
  hands: [[0.3, 0.3, 0.35], [0.2, 0.55, 0.3]], closed: [0.85, 0.2, 0.2],
};

function drawScene(vp, eyePos, viewport, clear, world = null) {
  const at = (m) => (world ? M.multiply(world, m) : m);
  renderer.begin(vp, eyePos, viewport, clear);
  if (!state.hello) return;
  const [hx, hy, top] = state.hello.table;
  renderer.draw(renderer.cube, at(M.fromPose([0, 0, top - 0.02], [0, 0, 0, 1], [hx, hy, 0.02])), COLORS.table);
  if (cloth && state.frames > 0) {
    vertexNormals(state.positions, tris, state.normals);
    cloth.update(state.positions, state.normals);
    renderer.draw(cloth, at(M.fromPose([0, 0, 0], [0, 0, 0, 1])), COLORS.clothFront, COLORS.clothBack);
  }
  for (let g = 0; g < 8; g++) {
    const c = state.holders[g] ? COLORS.held : g < 4 ? COLORS.corner : COLORS.middle;
    renderer.draw(renderer.cube, at(M.fromPose(M.add(state.grasp[g], [0, 0, 0.004]), [0, 0, 0, 1], [0.006, 0.006, 0.006])), c);
  }
  for (let h = 0; h < 2; h++) {
    const c = state.controllers[h];
    if (!c || !(c.flags & 1)) continue;
    const color = c.trigger > 0.5 ? COLORS.closed : COLORS.hands[h];
    // The body above the tool point, so the point itself stays visible.
    renderer.draw(renderer.cube, at(M.multiply(M.fromPose(c.pos, c.rot), M.fromPose([0, 0, 0.035], [0, 0, 0, 1], [0.012, 0.012, 0.03]))), color);
  }
}

// Input at 60 Hz on a timer, drawing on animation frames: a page that draws slowly
// (software WebGL) still moves its hands smoothly.
let last = performance.now();
setInterval(() => {
  const now = performance.now();
  const dt = Math.min(0.05, (now - last) / 1000);
  last = now;
  if (state.xr || !viewProj) return;
  updateHands(dt);
  if (state.hello) sendHands(desktopInput());
}, 1000 / 60);

function frame() {
  if (!state.xr) {
    updateCamera();
    drawScene(viewProj, eye, [0, 0, canvas.width, canvas.height], true);
  }
  requestAnimationFrame(frame);
}
updateCamera();
requestAnimationFrame(frame);

// ---------------------------------------------------------------------------------------
// XR
// ---------------------------------------------------------------------------------------

xrSupported().then((ok) => {
  $('xr').disabled = !ok;
  if (!ok) $('xr').title = 'WebXR immersive-vr is not available (a headset browser, or a secure context)';
});
$('xr').onclick = async () => {
  try {
    state.xr = true;
    await enterXR({ renderer, drawScene, sendHands, onEnd: () => { state.xr = false; } });
  } catch (err) {
    state.xr = false;
    $('error').textContent = `VR: ${err.message}`;
  }
};

window.__clothtool = { state, hands, camera, screenOfWorld, pick, send };

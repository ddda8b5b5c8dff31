// WebXR (immersive-vr): controller grip poses and analog triggers in, the scene drawn
// per eye. The table frame (z up, metres) sits in the XR frame (y up) in front of the
// user: table top 0.75 m above the floor (`local-floor`) or 0.45 m below the head
// (`local`), its centre 0.5 m ahead.

import * as M from './math.js';

export const TABLE_AHEAD_M = 0.5;

export async function xrSupported() {
  try {
    return !!(navigator.xr && (await navigator.xr.isSessionSupported('immersive-vr')));
  } catch {
    return false;
  }
}

// Rotation taking XR axes to table axes: +90° about x ((x, y, z) -> (x, -z, y)).
const Q_TABLE_FROM_XR = [Math.SQRT1_2, 0, 0, Math.SQRT1_2];

export function tableFromXR(p, tableY) {
  return [p[0], -(p[2] + TABLE_AHEAD_M), p[1] - tableY];
}

export function xrFromTable(p, tableY) {
  return [p[0], p[2] + tableY, -p[1] - TABLE_AHEAD_M];
}

// Column-major matrix: table frame -> XR frame.
function xrFromTableMatrix(tableY) {
  return new Float32Array([1, 0, 0, 0, 0, 0, -1, 0, 0, 1, 0, 0, 0, tableY, -TABLE_AHEAD_M, 1]);
}

export async function enterXR({ renderer, drawScene, sendHands, onEnd }) {
  const session = await navigator.xr.requestSession('immersive-vr', { optionalFeatures: ['local-floor'] });
  const gl = renderer.gl;
  if (gl.makeXRCompatible) await gl.makeXRCompatible();
  const layer = new XRWebGLLayer(session, gl);
  session.updateRenderState({ baseLayer: layer });
  let space;
  let tableY;
  try {
    space = await session.requestReferenceSpace('local-floor');
    tableY = 0.75;
  } catch {
    space = await session.requestReferenceSpace('local');
    tableY = -0.45;
  }
  const world = xrFromTableMatrix(tableY);
  const last = [0, 1].map((h) => ({ pos: [h ? 0.2 : -0.2, -0.6, 0.3], rot: [0, 0, 0, 1], trigger: 0, grip: false, line: false, tracked: false }));
  window.__clothtoolXR = { session, tableY, tableFromXR: (p) => tableFromXR(p, tableY), xrFromTable: (p) => xrFromTable(p, tableY) };
  session.addEventListener('end', () => { window.__clothtoolXR = null; onEnd(); });

  function onFrame(time, frame) {
    session.requestAnimationFrame(onFrame);
    const seen = [false, false];
    for (const src of session.inputSources) {
      if (!src.gripSpace) continue;
      const h = src.handedness === 'left' ? 0 : 1;
      const pose = frame.getPose(src.gripSpace, space);
      if (!pose) continue;
      const p = pose.transform.position, o = pose.transform.orientation;
      const buttons = src.gamepad ? src.gamepad.buttons : [];
      const trigger = buttons[0] ? Math.min(1, Math.max(0, buttons[0].value)) : 0;
      const grip = !!(buttons[1] && buttons[1].pressed);
      last[h] = {
        pos: tableFromXR([p.x, p.y, p.z], tableY),
        rot: M.quatNormalize(M.quatMultiply(Q_TABLE_FROM_XR, [o.x, o.y, o.z, o.w])),
        trigger, grip, line: grip, tracked: true,
      };
      seen[h] = true;
    }
    for (let h = 0; h < 2; h++) if (!seen[h]) Object.assign(last[h], { tracked: false, trigger: 0 });
    sendHands(last.map((h) => ({ ...h })));
    const viewer = frame.getViewerPose(space);
    if (!viewer) return;
    gl.bindFramebuffer(gl.FRAMEBUFFER, layer.framebuffer);
    gl.clearColor(0.93, 0.94, 0.96, 1);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    for (const view of viewer.views) {
      const vp = layer.getViewport(view);
      const viewProj = M.multiply(new Float32Array(view.projectionMatrix), new Float32Array(view.transform.inverse.matrix));
      const e = view.transform.position;
      const eye = [e.x, e.y, e.z];
      drawScene(viewProj, eye, [vp.x, vp.y, vp.width, vp.height], false, world);
    }
  }
  session.requestAnimationFrame(onFrame);
  return session;
}

// A small WebGL2 renderer: lit meshes with a colour per side (front and back faces of
// the cloth differ), one shader, one draw per object.

const VS = `#version 300 es
layout(location = 0) in vec3 position;
layout(location = 1) in vec3 normal;
uniform mat4 viewProj;
uniform mat4 model;
out vec3 vNormal;
out vec3 vWorld;
void main() {
  vec4 w = model * vec4(position, 1.0);
  vWorld = w.xyz;
  vNormal = mat3(model) * normal;
  gl_Position = viewProj * w;
}`;

const FS = `#version 300 es
precision highp float;
in vec3 vNormal;
in vec3 vWorld;
uniform vec3 front;
uniform vec3 back;
uniform vec3 eye;
out vec4 color;
void main() {
  vec3 n = normalize(vNormal);
  vec3 base = front;
  if (!gl_FrontFacing) { n = -n; base = back; }
  vec3 l = normalize(vec3(0.4, -0.3, 1.0));
  vec3 v = normalize(eye - vWorld);
  float diffuse = max(dot(n, l), 0.0);
  float spec = pow(max(dot(reflect(-l, n), v), 0.0), 24.0) * 0.15;
  color = vec4(base * (0.35 + 0.65 * diffuse) + spec, 1.0);
}`;

function compile(gl, type, src) {
  const s = gl.createShader(type);
  gl.shaderSource(s, src);
  gl.compileShader(s);
  if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
  return s;
}

export class Mesh {
  constructor(gl, positions, normals, indices, dynamic = false) {
    this.gl = gl;
    this.vao = gl.createVertexArray();
    gl.bindVertexArray(this.vao);
    const usage = dynamic ? gl.DYNAMIC_DRAW : gl.STATIC_DRAW;
    this.pbuf = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, this.pbuf);
    gl.bufferData(gl.ARRAY_BUFFER, positions, usage);
    gl.enableVertexAttribArray(0);
    gl.vertexAttribPointer(0, 3, gl.FLOAT, false, 0, 0);
    this.nbuf = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, this.nbuf);
    gl.bufferData(gl.ARRAY_BUFFER, normals, usage);
    gl.enableVertexAttribArray(1);
    gl.vertexAttribPointer(1, 3, gl.FLOAT, false, 0, 0);
    this.ibuf = gl.createBuffer();
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, this.ibuf);
    gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, indices, gl.STATIC_DRAW);
    this.count = indices.length;
    this.type = indices instanceof Uint32Array ? gl.UNSIGNED_INT : gl.UNSIGNED_SHORT;
    gl.bindVertexArray(null);
  }

  update(positions, normals) {
    const gl = this.gl;
    gl.bindBuffer(gl.ARRAY_BUFFER, this.pbuf);
    gl.bufferSubData(gl.ARRAY_BUFFER, 0, positions);
    gl.bindBuffer(gl.ARRAY_BUFFER, this.nbuf);
    gl.bufferSubData(gl.ARRAY_BUFFER, 0, normals);
  }
}

// Vertex normals of a triangle mesh (area weighted), into `out`.
export function vertexNormals(pos, tris, out) {
  out.fill(0);
  for (let t = 0; t < tris.length; t += 3) {
    const a = tris[t] * 3, b = tris[t + 1] * 3, c = tris[t + 2] * 3;
    const ux = pos[b] - pos[a], uy = pos[b + 1] - pos[a + 1], uz = pos[b + 2] - pos[a + 2];
    const vx = pos[c] - pos[a], vy = pos[c + 1] - pos[a + 1], vz = pos[c + 2] - pos[a + 2];
    const nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
    for (const i of [a, b, c]) { out[i] += nx; out[i + 1] += ny; out[i + 2] += nz; }
  }
  for (let i = 0; i < out.length; i += 3) {
    const n = Math.hypot(out[i], out[i + 1], out[i + 2]) || 1;
    out[i] /= n; out[i + 1] /= n; out[i + 2] /= n;
  }
  return out;
}

// A unit cube (-1..1) with flat normals: table, controllers, grasp markers.
export function cube(gl) {
  const p = [], n = [], idx = [];
  const faces = [[0, 1], [0, -1], [1, 1], [1, -1], [2, 1], [2, -1]];
  for (const [axis, s] of faces) {
    const u = (axis + 1) % 3, v = (axis + 2) % 3, base = p.length / 3;
    for (const [a, b] of [[-1, -1], [1, -1], [1, 1], [-1, 1]]) {
      const q = [0, 0, 0], m = [0, 0, 0];
      q[axis] = s; q[u] = a * s; q[v] = b;
      m[axis] = s;
      p.push(...q); n.push(...m);
    }
    idx.push(base, base + 1, base + 2, base, base + 2, base + 3);
  }
  return new Mesh(gl, new Float32Array(p), new Float32Array(n), new Uint16Array(idx));
}

export class Renderer {
  constructor(canvas, options = {}) {
    const gl = canvas.getContext('webgl2', { antialias: true, preserveDrawingBuffer: true, xrCompatible: true, ...options });
    if (!gl) throw new Error('WebGL2 is not available in this browser');
    this.gl = gl;
    const prog = gl.createProgram();
    gl.attachShader(prog, compile(gl, gl.VERTEX_SHADER, VS));
    gl.attachShader(prog, compile(gl, gl.FRAGMENT_SHADER, FS));
    gl.linkProgram(prog);
    if (!gl.getProgramParameter(prog, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(prog));
    this.prog = prog;
    this.u = {};
    for (const name of ['viewProj', 'model', 'front', 'back', 'eye']) this.u[name] = gl.getUniformLocation(prog, name);
    this.cube = cube(gl);
    gl.enable(gl.DEPTH_TEST);
  }

  begin(viewProj, eye, viewport, clear = true) {
    const gl = this.gl;
    gl.viewport(...viewport);
    if (clear) {
      gl.clearColor(0.93, 0.94, 0.96, 1);
      gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    }
    gl.useProgram(this.prog);
    gl.uniformMatrix4fv(this.u.viewProj, false, viewProj);
    gl.uniform3fv(this.u.eye, eye);
  }

  draw(mesh, model, front, back = front) {
    const gl = this.gl;
    gl.uniformMatrix4fv(this.u.model, false, model);
    gl.uniform3fv(this.u.front, front);
    gl.uniform3fv(this.u.back, back);
    gl.bindVertexArray(mesh.vao);
    gl.drawElements(gl.TRIANGLES, mesh.count, mesh.type, 0);
  }
}

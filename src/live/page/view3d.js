// The 3D view of the live page: the carved surface (GET /mesh, binary
// "VOCM"), the online Spine and the frame's skeleton (GET /spine) and the
// rig (GET /rig: capture volume, camera centres) in plain WebGL 1 with a
// small orbit camera. World coordinates, z up, session units.
"use strict";
(function () {
const LIMB_COLOURS = ["#e6194b", "#3cb44b", "#ffe119", "#4363d8", "#f58231", "#911eb4",
  "#46f0f0", "#f032e6", "#bcf60c", "#fabebe", "#008080", "#e6beff", "#9a6324", "#fffac8"];
function limbColour(id) {
  return id === null || id === undefined ? "#b0b8c4" : LIMB_COLOURS[id % LIMB_COLOURS.length];
}
function rgb(hex) {
  const n = parseInt(hex.slice(1), 16);
  return [(n >> 16 & 255) / 255, (n >> 8 & 255) / 255, (n & 255) / 255];
}
// Column-major 4x4 matrices.
function perspective(fovy, aspect, near, far) {
  const f = 1 / Math.tan(fovy / 2), d = near - far;
  return [f / aspect, 0, 0, 0, 0, f, 0, 0, 0, 0, (far + near) / d, -1, 0, 0, 2 * far * near / d, 0];
}
function sub(a, b) { return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]; }
function cross(a, b) { return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]; }
function norm(a) { const l = Math.hypot(a[0], a[1], a[2]) || 1; return [a[0] / l, a[1] / l, a[2] / l]; }
function dot(a, b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
function lookAt(eye, target, up) {
  const z = norm(sub(eye, target)), x = norm(cross(up, z)), y = cross(z, x);
  return [x[0], y[0], z[0], 0, x[1], y[1], z[1], 0, x[2], y[2], z[2], 0,
    -dot(x, eye), -dot(y, eye), -dot(z, eye), 1];
}
function multiply(a, b) {
  const o = new Array(16).fill(0);
  for (let c = 0; c < 4; c++) for (let r = 0; r < 4; r++)
    for (let k = 0; k < 4; k++) o[c * 4 + r] += a[k * 4 + r] * b[c * 4 + k];
  return o;
}
const MESH_VS = `attribute vec3 p; attribute vec3 n; uniform mat4 mvp; varying vec3 vn;
void main() { vn = n; gl_Position = mvp * vec4(p, 1.0); }`;
const MESH_FS = `precision mediump float; varying vec3 vn; uniform float alpha;
void main() { vec3 l1 = normalize(vec3(0.4, -0.5, 0.8)), l2 = normalize(vec3(-0.6, 0.7, 0.2));
  vec3 n = normalize(vn); float d = 0.30 + 0.55 * abs(dot(n, l1)) + 0.25 * max(dot(n, l2), 0.0);
  gl_FragColor = vec4(vec3(0.78, 0.82, 0.88) * d, alpha); }`;
const LINE_VS = `attribute vec3 p; attribute vec3 c; uniform mat4 mvp; uniform float size; varying vec3 vc;
void main() { vc = c; gl_Position = mvp * vec4(p, 1.0); gl_PointSize = size; }`;
const LINE_FS = `precision mediump float; varying vec3 vc; void main() { gl_FragColor = vec4(vc, 1.0); }`;

function program(gl, vs, fs) {
  const p = gl.createProgram();
  for (const [kind, src] of [[gl.VERTEX_SHADER, vs], [gl.FRAGMENT_SHADER, fs]]) {
    const s = gl.createShader(kind);
    gl.shaderSource(s, src); gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
    gl.attachShader(p, s);
  }
  gl.linkProgram(p);
  if (!gl.getProgramParameter(p, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(p));
  return p;
}

// Line (or point) geometry: positions and colours, flat arrays.
function Lines() { this.p = []; this.c = []; }
Lines.prototype.segment = function (a, b, col) { this.p.push(...a, ...b); this.c.push(...col, ...col); };
Lines.prototype.point = function (a, col) { this.p.push(...a); this.c.push(...col); };

function create(canvas) {
  const gl = canvas.getContext("webgl", { antialias: true, preserveDrawingBuffer: true });
  if (!gl) return null;
  const meshProg = program(gl, MESH_VS, MESH_FS), lineProg = program(gl, LINE_VS, LINE_FS);
  const buffers = {};
  function upload(name, data, target) {
    if (!buffers[name]) buffers[name] = gl.createBuffer();
    gl.bindBuffer(target || gl.ARRAY_BUFFER, buffers[name]);
    gl.bufferData(target || gl.ARRAY_BUFFER, data, gl.DYNAMIC_DRAW);
  }
  const ext = gl.getExtension("OES_element_index_uint");
  const view = { yaw: -0.9, pitch: 0.5, dist: 1.5, target: [0, 0, 0.35], show: {} };
  let mesh = null, rig = null, spine = null;
  let rigLines = new Lines(), rigPoints = new Lines(), spineLines = new Lines(), spinePoints = new Lines(),
    skelLines = new Lines();

  function setRig(r) {
    rig = r; rigLines = new Lines(); rigPoints = new Lines();
    const [x0, y0, z0] = r.volume.min, [x1, y1, z1] = r.volume.max, grey = [0.45, 0.5, 0.58];
    const corners = [];
    for (const z of [z0, z1]) for (const y of [y0, y1]) for (const x of [x0, x1]) corners.push([x, y, z]);
    for (const [a, b] of [[0, 1], [2, 3], [4, 5], [6, 7], [0, 2], [1, 3], [4, 6], [5, 7], [0, 4], [1, 5], [2, 6], [3, 7]])
      rigLines.segment(corners[a], corners[b], grey);
    // Floor grid (z = volume min), 10 cm cells, and the world axes.
    const floor = [0.32, 0.36, 0.42];
    for (let k = 0; k <= 10; k++) {
      const x = x0 + (x1 - x0) * k / 10, y = y0 + (y1 - y0) * k / 10;
      rigLines.segment([x, y0, z0], [x, y1, z0], floor); rigLines.segment([x0, y, z0], [x1, y, z0], floor);
    }
    const s = 0.15 * Math.max(x1 - x0, y1 - y0);
    rigLines.segment([0, 0, z0], [s, 0, z0], [0.9, 0.2, 0.2]);
    rigLines.segment([0, 0, z0], [0, s, z0], [0.2, 0.8, 0.3]);
    rigLines.segment([0, 0, z0], [0, 0, z0 + s], [0.3, 0.5, 1.0]);
    let far = 0;
    for (const c of r.cameras) {
      rigPoints.point(c.centre, [1.0, 0.85, 0.3]);
      far = Math.max(far, Math.hypot(c.centre[0], c.centre[1]));
    }
    view.target = [(x0 + x1) / 2, (y0 + y1) / 2, (z0 + z1) / 2];
    view.dist = 1.9 * Math.max(x1 - x0, y1 - y0, z1 - z0);
    view.far = Math.max(far * 3, view.dist * 4);
  }

  function setMesh(buf) {
    const dv = new DataView(buf);
    if (buf.byteLength < 16 || String.fromCharCode(dv.getUint8(0), dv.getUint8(1), dv.getUint8(2), dv.getUint8(3)) !== "VOCM") return;
    const nv = dv.getUint32(8, true), nt = dv.getUint32(12, true);
    const pos = new Float32Array(buf, 16, nv * 3), idx = new Uint32Array(buf, 16 + nv * 12, nt * 3);
    const nrm = new Float32Array(nv * 3);
    for (let t = 0; t < nt; t++) {
      const a = idx[3 * t] * 3, b = idx[3 * t + 1] * 3, c = idx[3 * t + 2] * 3;
      const u = [pos[b] - pos[a], pos[b + 1] - pos[a + 1], pos[b + 2] - pos[a + 2]];
      const v = [pos[c] - pos[a], pos[c + 1] - pos[a + 1], pos[c + 2] - pos[a + 2]];
      const n = cross(u, v);
      for (const k of [a, b, c]) { nrm[k] += n[0]; nrm[k + 1] += n[1]; nrm[k + 2] += n[2]; }
    }
    upload("mp", pos); upload("mn", nrm);
    const indices = ext ? idx : new Uint16Array(idx);
    upload("mi", indices, gl.ELEMENT_ARRAY_BUFFER);
    mesh = { frame: dv.getUint32(4, true), triangles: nt, vertices: nv };
  }

  function setSpine(s) {
    spine = s; spineLines = new Lines(); spinePoints = new Lines(); skelLines = new Lines();
    if (s && s.spine) for (const l of s.spine.limbs) {
      let col = rgb(limbColour(l.id));
      if (!l.observed) col = col.map(v => 0.45 * v + 0.3);
      for (let k = 1; k < l.nodes.length; k++) spineLines.segment(l.nodes[k - 1], l.nodes[k], col);
      for (const p of l.nodes) spinePoints.point(p, col);
    }
    if (s && s.skeleton) {
      for (const [a, b] of s.skeleton.edges) skelLines.segment(s.skeleton.nodes[a], s.skeleton.nodes[b], [0.95, 0.95, 0.95]);
      for (const t of s.skeleton.tips) spinePoints.point(s.skeleton.nodes[t], [1, 1, 1]);
    }
  }

  function drawLines(lines, mode, mvp, size) {
    if (!lines.p.length) return;
    gl.useProgram(lineProg);
    upload("lp", new Float32Array(lines.p)); bind(lineProg, "p");
    upload("lc", new Float32Array(lines.c)); bind(lineProg, "c");
    gl.uniformMatrix4fv(gl.getUniformLocation(lineProg, "mvp"), false, mvp);
    gl.uniform1f(gl.getUniformLocation(lineProg, "size"), size || 1);
    gl.drawArrays(mode, 0, lines.p.length / 3);
  }
  function bind(prog, name) {
    const loc = gl.getAttribLocation(prog, name);
    gl.enableVertexAttribArray(loc);
    gl.vertexAttribPointer(loc, 3, gl.FLOAT, false, 0, 0);
  }

  function draw() {
    const w = canvas.width, h = canvas.height;
    gl.viewport(0, 0, w, h);
    gl.clearColor(0.125, 0.15, 0.185, 1); gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    const cp = Math.cos(view.pitch), t = view.target;
    const eye = [t[0] + view.dist * cp * Math.cos(view.yaw), t[1] + view.dist * cp * Math.sin(view.yaw),
      t[2] + view.dist * Math.sin(view.pitch)];
    const mvp = multiply(perspective(0.8, w / h, view.dist / 50, view.far || 50), lookAt(eye, t, [0, 0, 1]));
    gl.enable(gl.DEPTH_TEST); gl.disable(gl.BLEND);
    if (view.show.rig !== false) { drawLines(rigLines, gl.LINES, mvp); drawLines(rigPoints, gl.POINTS, mvp, 6); }
    if (mesh && view.show.mesh !== false) {
      gl.useProgram(meshProg);
      gl.bindBuffer(gl.ARRAY_BUFFER, buffers.mp); bind(meshProg, "p");
      gl.bindBuffer(gl.ARRAY_BUFFER, buffers.mn); bind(meshProg, "n");
      gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, buffers.mi);
      gl.uniformMatrix4fv(gl.getUniformLocation(meshProg, "mvp"), false, mvp);
      // Translucent surface over an opaque depth pass: the Spine shows through.
      const xray = view.show.spine !== false || view.show.skeleton;
      gl.uniform1f(gl.getUniformLocation(meshProg, "alpha"), xray ? 0.55 : 1.0);
      if (xray) { gl.enable(gl.BLEND); gl.blendFunc(gl.SRC_ALPHA, gl.ONE_MINUS_SRC_ALPHA); }
      gl.drawElements(gl.TRIANGLES, mesh.triangles * 3, ext ? gl.UNSIGNED_INT : gl.UNSIGNED_SHORT, 0);
      gl.disable(gl.BLEND);
    }
    gl.disable(gl.DEPTH_TEST);
    if (view.show.skeleton) drawLines(skelLines, gl.LINES, mvp);
    if (view.show.spine !== false) { drawLines(spineLines, gl.LINES, mvp); drawLines(spinePoints, gl.POINTS, mvp, 5); }
  }

  // Orbit camera: drag to orbit, shift-drag to pan, wheel to zoom.
  let drag = null;
  canvas.addEventListener("mousedown", e => { drag = { x: e.clientX, y: e.clientY, pan: e.shiftKey }; });
  window.addEventListener("mouseup", () => { drag = null; });
  window.addEventListener("mousemove", e => {
    if (!drag) return;
    const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
    drag.x = e.clientX; drag.y = e.clientY;
    if (drag.pan) {
      const s = view.dist / canvas.height, c = Math.cos(view.yaw), si = Math.sin(view.yaw);
      view.target = [view.target[0] + s * dx * si, view.target[1] - s * dx * c, view.target[2] + s * dy];
    } else {
      view.yaw -= dx * 0.008;
      view.pitch = Math.max(-1.5, Math.min(1.5, view.pitch + dy * 0.008));
    }
    draw();
  });
  canvas.addEventListener("wheel", e => {
    e.preventDefault(); view.dist *= Math.exp(e.deltaY * 0.001); draw();
  }, { passive: false });
  return { setRig, setMesh, setSpine, draw, view, info: () => ({ mesh, spine, rig }) };
}
window.View3D = { create, limbColour };
})();

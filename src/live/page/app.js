// The live page's panels: polls GET /status, refreshes the camera
// thumbnails, the 3D view's mesh and Spine when a new frame set is shown,
// draws the |E_t| histogram and the calibration figures, and sends
// POST /session/start|stop. Writes its layout and the frame counters it
// saw into <body data-*> for the browser test.
"use strict";
const $ = id => document.getElementById(id);
const view = window.View3D.create($("view3d"));
const seen = { first: null, last: null, previewFrame: null, meshFrame: null, thumbnails: 0 };
function fixed(v, d) { return v === null || v === undefined ? "\u2013" : Number(v).toFixed(d); }
function cell(row, text, cls) {
  const td = row.insertCell(); td.textContent = text; if (cls) td.className = cls;
}
function token() { return $("token").value.trim(); }

async function control(what) {
  const headers = token() ? { Authorization: "Bearer " + token() } : {};
  const r = await fetch("/session/" + what, { method: "POST", headers });
  let body = {}; try { body = await r.json(); } catch (e) { /* empty */ }
  $("session-state").textContent = r.ok ? (body.dir ? body.state + ": " + body.dir : body.state)
    : r.status + ": " + (body.error || r.statusText);
}
$("start").onclick = () => control("start");
$("stop").onclick = () => control("stop");
for (const k of ["mesh", "spine", "skeleton", "rig"]) {
  const box = $("show-" + k);
  view && (view.view.show[k] = box.checked);
  box.onchange = () => { if (view) { view.view.show[k] = box.checked; view.draw(); } };
}

function figures(s) {
  const rows = [
    ["throughput", fixed(s.throughput_fps, 1) + " sets/s (mean " + fixed(s.mean_throughput_fps, 1) + ", nominal " + fixed(s.fps, 0) + ")"],
    ["end to end p95", s.latency_ms.end_to_end ? fixed(s.latency_ms.end_to_end.p95, 0) + " ms" : "\u2013"],
    ["frame sets", s.frame_sets + " assembled, " + s.frames_processed + " processed, " + s.frames_skipped + " skipped"],
    ["drops", s.cameras.reduce((a, c) => a + c.drops, 0) + " frames, ring dropped " + s.queue.dropped + " sets"],
    ["queue", s.queue.depth + " / " + s.queue.capacity],
    ["sync spread", fixed(s.last_spread_ms, 2) + " ms"],
    ["|E_t| now, K", (s.tips ?? "\u2013") + ", K " + (s.k ?? "\u2013")],
  ];
  if (s.spine) rows.push(["Spine", s.spine.state + (s.spine.k !== null ? ", K " + s.spine.k : "") +
    (s.spine.reference_frame !== null ? ", reference frame " + s.spine.reference_frame : "")]);
  if (s.recording) rows.push(["recording", s.recording.frames_written + " frames to " + s.recording.dir +
    (s.recording.failed ? " (stopped: " + s.recording.failed + ")" : "")]);
  $("figures").replaceChildren(...rows.flatMap(([k, v]) => {
    const dt = document.createElement("dt"), dd = document.createElement("dd");
    dt.textContent = k; dd.textContent = v; return [dt, dd];
  }));
  const lat = document.querySelector("#latency tbody");
  lat.replaceChildren();
  for (const name of ["segment", "carve", "surface", "skeleton", "queue", "end_to_end"]) {
    const p = s.latency_ms[name];
    if (!p) continue;
    const r = lat.insertRow();
    cell(r, name.replace(/_/g, " ")); cell(r, fixed(p.p50, 1)); cell(r, fixed(p.p95, 1)); cell(r, fixed(p.p99, 1));
  }
}

function cameraTable(s) {
  const cams = document.querySelector("#cameras tbody");
  cams.replaceChildren();
  for (const c of s.cameras) {
    const r = cams.insertRow();
    cell(r, c.name); cell(r, fixed(c.fps, 1)); cell(r, c.frames);
    cell(r, c.drops, c.drops ? "bad" : ""); cell(r, c.late); cell(r, c.overflow);
    cell(r, c.bad_frames, c.bad_frames ? "bad" : ""); cell(r, c.sequence_gaps); cell(r, c.missing);
    cell(r, c.backwards);
    cell(r, fixed(c.sync_skew_ms, 2)); cell(r, fixed(c.sync_skew_max_ms, 2));
    cell(r, c.last_error || (c.ended ? "ended" : "ok"), c.last_error || c.ended ? "bad" : "");
  }
}

function thumbnails(s) {
  const box = $("thumbnails");
  if (box.children.length !== s.cameras.length) {
    box.replaceChildren(...s.cameras.map((c, i) => {
      const f = document.createElement("figure"), img = document.createElement("img"), cap = document.createElement("figcaption");
      img.alt = c.name; img.id = "thumb-" + i;
      img.onload = () => { seen.thumbnails++; };
      f.append(img, cap); return f;
    }));
  }
  s.cameras.forEach((c, i) => {
    box.children[i].querySelector("figcaption").textContent = c.name + "  " + fixed(c.fps, 1) + " fps" + (c.drops ? "  " + c.drops + " dropped" : "");
  });
  const frame = s.preview ? s.preview.frame : null;
  if (frame !== null && frame !== seen.previewFrame) {
    seen.previewFrame = frame;
    s.cameras.forEach((c, i) => { $("thumb-" + i).src = "/camera/" + i + ".png?f=" + frame; });
  }
}

function histogram(s) {
  const cv = $("histogram"), g = cv.getContext("2d"), w = cv.width, h = cv.height;
  g.clearRect(0, 0, w, h);
  const entries = Object.entries(s.tip_histogram || {}).map(([k, v]) => [Number(k), v]);
  g.fillStyle = "#5d6878"; g.font = "11px system-ui";
  if (!entries.length) { g.fillText("no skeleton yet", 10, h / 2); return; }
  const maxTips = Math.max(...entries.map(e => e[0]), 6), maxN = Math.max(...entries.map(e => e[1]));
  const bw = (w - 30) / (maxTips + 1), base = h - 18;
  for (let t = 0; t <= maxTips; t++) {
    const n = (entries.find(e => e[0] === t) || [t, 0])[1], bh = n / maxN * (base - 14);
    g.fillStyle = t === s.k ? "#1769c2" : "#9fb3cc";
    g.fillRect(24 + t * bw + 2, base - bh, bw - 4, bh);
    g.fillStyle = "#1d2430"; g.textAlign = "center";
    g.fillText(String(t), 24 + t * bw + bw / 2, h - 5);
    if (n) g.fillText(String(n), 24 + t * bw + bw / 2, base - bh - 3);
  }
  g.textAlign = "left"; g.fillStyle = "#5d6878"; g.fillText("frames", 0, 10);
}

function calibration(s) {
  const c = s.calibration, panel = $("calibration-panel");
  panel.hidden = !c;
  if (!c) return;
  $("view-info").textContent = "calibration capture: no surface is carved";
  $("calibration-info").textContent = c.frames + " frame sets, " + c.usable_frames + " with the wand in 2+ cameras; wand score (prior) " +
    fixed(c.wand_score, 2) + ", mean length " + fixed(c.wand_length_mean, 3) + " of " + fixed(c.wand_length, 3);
  // The co-observation graph: cameras on a circle, linked pairs drawn thick.
  const cv = $("pair-graph"), g = cv.getContext("2d"), n = c.cameras.length, r = cv.width / 2 - 30;
  g.clearRect(0, 0, cv.width, cv.height);
  const at = i => [cv.width / 2 + r * Math.cos(2 * Math.PI * i / n - Math.PI / 2), cv.height / 2 + r * Math.sin(2 * Math.PI * i / n - Math.PI / 2)];
  const top = Math.max(1, ...c.pairs.map(p => p.frames));
  for (const p of c.pairs) {
    const [a, b] = p.cameras.map(at), linked = p.frames >= c.min_shared_frames;
    g.strokeStyle = linked ? "rgba(23,105,194,0.8)" : "rgba(192,38,45,0.5)";
    g.lineWidth = linked ? 1 + 4 * p.frames / top : 1;
    g.beginPath(); g.moveTo(...a); g.lineTo(...b); g.stroke();
  }
  const group = new Map(); c.groups.forEach((gr, k) => gr.forEach(i => group.set(i, k)));
  c.cameras.forEach((cam, i) => {
    const [x, y] = at(i);
    g.fillStyle = group.get(i) === 0 ? "#1d8a4c" : "#c0262d";
    g.beginPath(); g.arc(x, y, 6, 0, 2 * Math.PI); g.fill();
    g.fillStyle = "#1d2430"; g.font = "10px system-ui"; g.textAlign = "center";
    g.fillText(cam.camera + " (" + cam.detected + ")", x, y + (y > cv.height / 2 ? 17 : -10));
  });
  // Coverage heat maps, one per camera.
  const box = $("heatmaps");
  if (box.children.length !== n) box.replaceChildren(...c.cameras.map(() => {
    const f = document.createElement("figure"), k = document.createElement("canvas"), cap = document.createElement("figcaption");
    k.width = 100; k.height = 75; f.append(k, cap); return f;
  }));
  c.cameras.forEach((cam, i) => {
    const f = box.children[i], k = f.querySelector("canvas"), kg = k.getContext("2d");
    const rows = cam.heat.length, cols = cam.heat[0].length, peak = Math.max(1, ...cam.heat.flat());
    for (let y = 0; y < rows; y++) for (let x = 0; x < cols; x++) {
      const v = cam.heat[y][x] / peak;
      kg.fillStyle = cam.heat[y][x] ? `rgb(${255 * Math.min(1, 2 * v)},${255 * Math.min(1, 2 * v) * 0.6 + 60},${80 * (1 - v)})` : "#2a2f38";
      kg.fillRect(x * k.width / cols, y * k.height / rows, k.width / cols - 1, k.height / rows - 1);
    }
    f.querySelector("figcaption").textContent = cam.camera + " " + cam.detected + " wand, " + (cam.no_blob + cam.one_blob + cam.too_many + cam.too_large) +
      " rejected, " + Math.round(100 * cam.coverage) + "% covered";
  });
}

function limbLegend(sp) {
  const box = $("limbs");
  if (!sp || !sp.spine) { box.textContent = sp && sp.skeleton ? "skeleton only: the online Spine has no reference yet" : ""; return; }
  box.replaceChildren(...sp.spine.limbs.filter(l => l.id !== null).sort((a, b) => a.id - b.id).map(l => {
    const e = document.createElement("span"), sw = document.createElement("i");
    e.className = "limb" + (l.observed ? "" : " unseen"); sw.style.background = window.View3D.limbColour(l.id);
    e.append(sw, "limb " + l.id + (l.observed ? "" : " (interpolated)")); return e;
  }));
}

async function refreshView(frame) {
  if (!view || frame === seen.meshFrame) return;
  seen.meshFrame = frame;
  const [m, sp] = await Promise.all([fetch("/mesh", { cache: "no-store" }), fetch("/spine", { cache: "no-store" })]);
  if (m.status === 200) view.setMesh(await m.arrayBuffer());
  const spine = sp.status === 200 ? await sp.json() : null;
  view.setSpine(spine); limbLegend(spine); view.draw();
  const info = view.info();
  $("view-info").textContent = info.mesh ? "frame set " + info.mesh.frame + ", " + info.mesh.triangles + " triangles" +
    (spine && spine.spine ? ", " + spine.spine.k + " tip limbs" : "") : "";
}

function layout() {
  const rect = el => { const r = el.getBoundingClientRect(); return [r.left, r.top, r.width, r.height].map(Math.round); };
  const b = document.body.dataset;
  b.view3d = JSON.stringify(rect($("view3d")));
  b.thumbnails = JSON.stringify([...document.querySelectorAll("#thumbnails img")].filter(i => i.complete && i.naturalWidth).map(rect));
  b.framesFirst = seen.first; b.framesLast = seen.last; b.webgl = view ? "yes" : "no";
  b.meshFrame = seen.meshFrame;
}

async function refresh() {
  try {
    const s = await (await fetch("/status", { cache: "no-store" })).json();
    if (seen.first === null) seen.first = s.frames_processed;
    seen.last = s.frames_processed;
    $("frame-counter").textContent = s.frames_processed;
    $("state").textContent = s.state; $("state").className = "badge " + s.state;
    if (s.session) $("session-state").textContent = "session: " + s.session.state + (s.session.dir ? " \u2192 " + s.session.dir : "");
    const alarms = [s.calibration && s.calibration.alarm, s.last_error].filter(Boolean);
    $("alarm").hidden = !alarms.length; $("alarm").textContent = alarms.join(" \u00b7 ");
    figures(s); cameraTable(s); thumbnails(s); histogram(s); calibration(s);
    if (s.preview) await refreshView(s.preview.frame);
  } catch (e) {
    $("state").textContent = "no status"; $("state").className = "badge";
  }
  layout();
}
if (!view) $("view-info").textContent = "WebGL is not available in this browser";
(async () => {
  try { const r = await fetch("/rig"); if (r.status === 200 && view) { view.setRig(await r.json()); view.draw(); } } catch (e) { /* later */ }
  refresh();
  setInterval(refresh, 500);
})();

// The viewer's page (server.h): one HTML document with its CSS and JavaScript, no external files.
// Controls: drag to orbit, shift-drag or right-drag to pan, wheel to zoom, W A S D Q E to fly,
// K to add the current camera to the path; while the camera moves it asks for a third of the
// resolution and refines to the full one 250 ms after it stops; one frame in flight at a time.
// The stats end with the number of frames shown (tests/view/browser_test.py reads it).
// window.smoeStats records, for scripts (bench/view_latency.py), when each camera change happened
// and when each frame was requested, answered, decoded and shown (performance.now(), ms); nothing
// on the page changes and the frame loop never waits for it. The images
// are not draggable: a drag on one would start the browser's drag and drop, which cancels the
// pointer (the orbit stopped after a few pixels). The render is a canvas: a preview (a third of
// the resolution) is drawn at the full frame's size, so the view does not shrink while it moves;
// its data-shown attribute is the request number (nReq) of the frame drawn last.
#include "smoe/view/server.h"

namespace smoe {

const std::string& ViewerPage() {
  static const std::string page = R"HTML(<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>smoe view</title>
<meta name="viewport" content="width=device-width, initial-scale=1">
<link rel="icon" href="data:,">
<style>
body { margin: 0; font: 13px system-ui, sans-serif; background: #111; color: #ddd; display: flex; height: 100vh; }
#side { width: 260px; padding: 10px; box-sizing: border-box; overflow-y: auto; background: #1b1b1b; }
#main { flex: 1; display: flex; align-items: center; justify-content: center; gap: 8px; overflow: hidden; }
#view { cursor: grab; touch-action: none; }
#gt { max-width: 48%; max-height: 100%; display: none; }
label { display: block; margin-top: 8px; color: #aaa; }
select, button { width: 100%; margin-top: 3px; background: #2a2a2a; color: #ddd; border: 1px solid #444; padding: 4px; }
#stats { margin-top: 10px; white-space: pre; font-family: ui-monospace, monospace; font-size: 12px; }
#err { color: #f77; margin-top: 8px; white-space: pre-wrap; }
.hint { color: #888; margin-top: 10px; line-height: 1.4; }
</style></head><body>
<div id="side">
  <b>smoe view</b>
  <label>method <select id="method"></select></label>
  <label>cull <select id="cull"><option>bvh</option><option>object</option><option>none</option></select></label>
  <label>resolution <select id="res"><option value="camera">the camera's own</option><option>512x512</option>
    <option>1280x720</option><option>1920x1080</option></select></label>
  <label>format <select id="format"><option>jpeg</option><option>png</option></select></label>
  <label>camera of the data set <select id="camera"><option value="">(free camera)</option></select></label>
  <button id="key">add camera to path (K)</button>
  <button id="save">save path as RIG.json (0 cameras)</button>
  <div id="stats"></div><div id="err"></div>
  <div class="hint">drag: orbit &middot; shift-drag or right-drag: pan &middot; wheel: zoom &middot;
    W A S D Q E: fly &middot; a test camera shows its ground truth beside the render.
    <code>smoe render --dataset RIG.json --split all</code> renders a saved path.</div>
</div>
<div id="main"><canvas id="view" width="1" height="1"></canvas><img id="gt" alt="ground truth" draggable="false"></div>
<script>
"use strict";
const $ = (id) => document.getElementById(id);
const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
const add = (a, b) => [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
const mul = (a, s) => [a[0] * s, a[1] * s, a[2] * s];
const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
const norm = (a) => mul(a, 1 / Math.hypot(a[0], a[1], a[2]));
// Rodrigues: v rotated by angle about the unit axis k.
const rot = (v, k, a) => add(add(mul(v, Math.cos(a)), mul(cross(k, v), Math.sin(a))), mul(k, dot(k, v) * (1 - Math.cos(a))));

let info = null, cam = { eye: [0, 0.5, 2.5], target: [0, 0, 0], up: [0, 1, 0], fov: 50, w: 512, h: 512 };
let snapped = "", inflight = false, pending = null, idleTimer = null, path = [];
let nFrames = 0;  // frames shown since the page loaded (the stats' last line)
let nReq = 0, lastDrawn = 0;  // request order: a frame decoded after a newer one is not drawn
// Timestamps for scripts, the last STATS_KEEP of each kind. inputs: {seq, kind, t: handler ran, ts:
// the event's timeStamp}; every camera change increments seq. frames: {seq: the last camera change
// the request carries, preview, res, sent, headers: fetch resolved, body: bytes in, decoded:
// img.decode() resolved, shown: the first animation frame after that (the frame that paints it),
// or superseded: a newer image replaced it first; server: render, raycast, shade, encode (ms), bytes}.
// A frame reflects input i when its seq >= i's seq. take() returns both lists and empties them.
const STATS_KEEP = 4000;
let camSeq = 0;
window.smoeStats = { inputs: [], frames: [],
  take() { const o = { inputs: this.inputs, frames: this.frames }; this.inputs = []; this.frames = []; return o; } };
function keep(list, x) { list.push(x); if (list.length > STATS_KEEP) list.splice(0, list.length - STATS_KEEP); }

// The full frame's size: a preview is drawn at it, scaled up, so the view keeps its size.
function fullSize() { return $("res").value === "camera" ? [cam.w, cam.h] : $("res").value.split("x").map(Number); }

// The canvas's size on the page: the full frame, shrunk to fit (beside the ground truth, half).
function layout(full) {
  const c = $("view"), box = $("main"), share = $("gt").style.display === "block" ? 0.5 : 1;
  const s = Math.min(1, (box.clientWidth * share - 8) / full[0], box.clientHeight / full[1]);
  c.style.width = Math.floor(full[0] * s) + "px"; c.style.height = Math.floor(full[1] * s) + "px";
}
window.addEventListener("resize", () => layout(fullSize()));

function params(preview) {
  const q = new URLSearchParams();
  q.set("method", $("method").value); q.set("cull", $("cull").value); q.set("format", $("format").value);
  let [w, h] = fullSize();
  if (preview) { w = Math.max(16, Math.round(w / 3)); h = Math.max(16, Math.round(h / 3)); }
  q.set("res", w + "x" + h);
  if (snapped && !preview) q.set("camera", snapped);
  else {
    q.set("eye", cam.eye.join(",")); q.set("look_at", cam.target.join(","));
    q.set("up", cam.up.join(",")); q.set("fov", String(cam.fov));
  }
  return q;
}

function frame(preview) {
  if (inflight) { pending = preview; return; }
  inflight = true;
  const t0 = performance.now(), q = params(preview);
  const st = { seq: camSeq, preview, res: q.get("res"), sent: t0 };
  fetch("/frame?" + q).then(async (r) => {
    if (!r.ok) throw new Error(await r.text());
    const h = (k) => r.headers.get("X-Smoe-" + k);
    st.headers = performance.now();
    const blob = await r.blob();
    st.body = performance.now();
    Object.assign(st, { render: +h("Render-Ms"), raycast: +h("Raycast-Ms"), shade: +h("Shade-Ms"),
                        encode: +h("Encode-Ms"), bytes: blob.size });
    keep(smoeStats.frames, st);
    // createImageBitmap decodes off the main thread and the canvas shows the bitmap at once
    // (an <img> went through the page's image pipeline: 14.7 ms from bytes to decoded at 170x170).
    const mine = ++nReq, full = fullSize();
    createImageBitmap(blob).then((bm) => {
      st.decoded = performance.now();
      if (mine < lastDrawn) { st.superseded = true; bm.close(); return; }
      lastDrawn = mine;
      const c = $("view");
      if (c.width !== bm.width || c.height !== bm.height) { c.width = bm.width; c.height = bm.height; }
      c.getContext("2d").drawImage(bm, 0, 0);
      bm.close();
      layout(full);
      c.dataset.shown = String(mine);
      requestAnimationFrame(() => { st.shown = performance.now(); });
    }, () => { st.superseded = true; });
    $("stats").textContent = `${h("Method")} ${preview ? "(moving)" : ""}\nframe   ${(performance.now() - t0).toFixed(1)} ms\n` +
      `ray cast ${h("Raycast-Ms")} ms\nshade   ${h("Shade-Ms")} ms\nencode  ${h("Encode-Ms")} ms\n` +
      `kernels/pixel ${h("Kernels-Per-Pixel")}\nframes  ${++nFrames}`;
    $("err").textContent = "";
  }).catch((e) => { $("err").textContent = String(e.message || e); }).finally(() => {
    inflight = false;
    if (pending !== null) { const p = pending; pending = null; frame(p); }
  });
}

// A camera move: a preview now, the full resolution once the camera rests.
function moved(kind, e) {
  keep(smoeStats.inputs, { seq: ++camSeq, kind, t: performance.now(), ts: e ? e.timeStamp : null });
  if (snapped) { snapped = ""; $("camera").value = ""; $("gt").style.display = "none"; }
  frame(true);
  clearTimeout(idleTimer);
  idleTimer = setTimeout(() => frame(false), 250);
}

function snap(i) {
  const c = info.cameras[i];
  cam = { eye: c.eye, target: c.look_at, up: c.up, fov: c.fov, w: c.width, h: c.height };
  snapped = c.name;
  keep(smoeStats.inputs, { seq: ++camSeq, kind: "snap", t: performance.now(), ts: null });
  $("camera").value = c.name;
  if (c.split === "test" && c.ground_truth) {
    $("gt").src = "/groundtruth?camera=" + encodeURIComponent(c.name); $("gt").style.display = "block";  // not "": the stylesheet hides #gt
  } else $("gt").style.display = "none";
  frame(false);
}

let drag = null;
$("view").addEventListener("pointerdown", (e) => { drag = { x: e.clientX, y: e.clientY, pan: e.shiftKey || e.button === 2 }; $("view").setPointerCapture(e.pointerId); });
$("view").addEventListener("pointerup", () => { drag = null; });
$("view").addEventListener("pointercancel", () => { drag = null; });
$("view").addEventListener("contextmenu", (e) => e.preventDefault());
$("view").addEventListener("pointermove", (e) => {
  if (!drag) return;
  const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
  drag.x = e.clientX; drag.y = e.clientY;
  const f = sub(cam.target, cam.eye), dist = Math.hypot(...f), fwd = norm(f);
  const right = norm(cross(fwd, cam.up)), up = cross(right, fwd);
  if (drag.pan) {
    const s = dist * Math.tan(cam.fov * Math.PI / 360) * 2 / $("view").clientHeight;
    const d = add(mul(right, -dx * s), mul(up, dy * s));
    cam.eye = add(cam.eye, d); cam.target = add(cam.target, d);
  } else {
    let v = sub(cam.eye, cam.target);
    v = rot(v, norm(cam.up), -dx * 0.01);
    const r2 = norm(cross(norm(mul(v, -1)), cam.up)), nv = rot(v, r2, -dy * 0.01);
    if (Math.abs(dot(norm(nv), norm(cam.up))) < 0.995) v = nv;  // not over the pole
    cam.eye = add(cam.target, v);
  }
  moved(drag.pan ? "pan" : "orbit", e);
});
$("view").addEventListener("wheel", (e) => {
  e.preventDefault();
  cam.eye = add(cam.target, mul(sub(cam.eye, cam.target), Math.exp(e.deltaY * 0.001)));
  moved("wheel", e);
}, { passive: false });
document.addEventListener("keydown", (e) => {
  if (e.target.tagName === "SELECT") return;
  const fwd = norm(sub(cam.target, cam.eye)), right = norm(cross(fwd, cam.up));
  const step = 0.03 * Math.hypot(...sub(cam.target, cam.eye));
  const m = { w: mul(fwd, step), s: mul(fwd, -step), d: mul(right, step), a: mul(right, -step),
              e: mul(norm(cam.up), step), q: mul(norm(cam.up), -step) }[e.key.toLowerCase()];
  if (m) { cam.eye = add(cam.eye, m); cam.target = add(cam.target, m); moved("key", e); }
  if (e.key.toLowerCase() === "k") addKey();
});

function addKey() {
  path.push({ eye: cam.eye.slice(), target: cam.target.slice(), up: cam.up.slice(), fov: cam.fov });
  $("save").textContent = `save path as RIG.json (${path.length} cameras)`;
}
$("key").onclick = addKey;
// A RIG.json in the transforms.json convention smoe reads (camera-to-world, OpenGL axes).
$("save").onclick = () => {
  if (!path.length) return;
  let [w, h] = $("res").value === "camera" ? [cam.w, cam.h] : $("res").value.split("x").map(Number);
  const fy = 0.5 * h / Math.tan(path[0].fov * Math.PI / 360);
  const frames = path.map((p, i) => {
    const back = norm(sub(p.eye, p.target)), right = norm(cross(p.up, back)), up = cross(back, right);
    return { file_path: `images/${String(i).padStart(4, "0")}.png`, transform_matrix: [
      [right[0], up[0], back[0], p.eye[0]], [right[1], up[1], back[1], p.eye[1]],
      [right[2], up[2], back[2], p.eye[2]], [0, 0, 0, 1]] };
  });
  const names = frames.map((f) => f.file_path);
  const rig = { camera_model: "PINHOLE", w, h, fl_x: fy, fl_y: fy, cx: w / 2, cy: h / 2, frames,
                train_filenames: names, val_filenames: names, test_filenames: names };
  const a = document.createElement("a");
  a.href = URL.createObjectURL(new Blob([JSON.stringify(rig, null, 1)], { type: "application/json" }));
  a.download = "RIG.json"; a.click();
};
for (const id of ["method", "cull", "res", "format"]) $(id).onchange = () => frame(false);
$("camera").onchange = () => {
  const i = info.cameras.findIndex((c) => c.name === $("camera").value);
  if (i >= 0) snap(i); else { snapped = ""; $("gt").style.display = "none"; frame(false); }
};

fetch("/cameras").then((r) => r.json()).then((j) => {
  info = j;
  for (const m of j.methods) $("method").add(new Option(m, m));
  for (const c of j.cameras) $("camera").add(new Option(`${c.name} (${c.split})`, c.name));
  if (j.start >= 0) snap(j.start); else frame(false);
});
</script></body></html>
)HTML";
  return page;
}

}  // namespace smoe

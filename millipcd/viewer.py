"""A self-contained interactive point-cloud page (one HTML file, vanilla WebGL, no network).

The loading behind ``millipcd view`` (PLY or capture files -> named clouds -> PNG and/or this page) is
:mod:`millipcd.view`; the headless-Chromium check of a page is :mod:`millipcd.testing.browser`.

The page embeds each cloud as a base64 little-endian Float32Array (xyz interleaved, metres, centred on the
scene so float32 keeps millimetres) and draws it with a ~200-line WebGL renderer: orbit (drag), zoom (wheel),
pan (right- or shift-drag), one checkbox per cloud, colour by height or by cloud, side-by-side or overlaid,
point size, and the radar trajectory as a red line. After each frame it records what it drew on ``<body>``:
``data-status`` ("drawn" | "no-webgl"), ``data-points-drawn``, ``data-lit-pixels`` (first frame: pixels that
differ from the background), ``data-camera`` ([yaw, pitch, distance, target xyz]) and ``data-errors``
(script errors seen) -- so a headless browser can check it.
"""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path

import numpy as np

from millipcd.viz import _subsample, inside, scene_bounds

# Cloud colours for "colour by cloud" and the legend; red is left out because it marks the trajectory.
PALETTE = ["#4c9be8", "#f5a623", "#5cc98a", "#c678dd", "#e5c07b", "#56b6c2", "#d19a66", "#98c379"]


def _as_xyz(name, xyz) -> np.ndarray:
    """float64 [N, 3] with non-finite rows dropped; ValueError naming the cloud when the shape is wrong."""
    a = np.asarray(xyz, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"cloud {name!r}: expected an xyz array [N, 3], got shape {a.shape}")
    return a[np.isfinite(a).all(axis=1)]


def _rgb(color) -> list[float]:
    from matplotlib.colors import to_rgb

    return [round(float(c), 4) for c in to_rgb(color)]


def _b64(a: np.ndarray) -> str:
    return base64.b64encode(np.ascontiguousarray(a, dtype="<f4").tobytes()).decode("ascii")


GROUND_TRUTH_ALPHA = 0.3


def viewer_payload(clouds: dict, title: str = "", trajectory=None, colors=None, max_points: int = 60000) -> dict:
    """The JSON object the page reads (see ``write_viewer_html``): positions centred on the scene box
    (``viz.scene_bounds``: framed on the first cloud plus the trajectory, points outside it left out)."""
    names = list(clouds)
    arrays = [_as_xyz(n, clouds[n]) for n in names]
    traj = None if trajectory is None else _as_xyz("trajectory", trajectory)
    lo, hi = scene_bounds(arrays, traj)
    center = (lo + hi) / 2
    colors = dict(colors or {})
    entries = []
    for i, (name, xyz) in enumerate(zip(names, arrays)):
        shown = _subsample(xyz[inside(xyz, lo, hi)], max_points, seed=i)
        entries.append({"name": str(name), "count": int(len(xyz)), "shown": int(len(shown)),
                        "color": _rgb(colors.get(name, PALETTE[i % len(PALETTE)])),
                        # the ground truth is a dense surface: drawn as light, see-through points so that
                        # it does not read as an opaque box and the clouds inside it stay visible
                        "alpha": GROUND_TRUTH_ALPHA if "ground truth" in str(name).lower() else 1.0,
                        "xyz": _b64(shown - center)})
    return {"title": title, "center": center.tolist(), "extent": (hi - lo).tolist(),
            "zrange": [float(lo[2]), float(hi[2])], "clouds": entries,
            "trajectory": None if traj is None or len(traj) < 2 else _b64(traj - center)}


def write_viewer_html(clouds: dict, path, title: str = "", trajectory=None, colors=None,
                      max_points: int = 60000) -> Path:
    """Write one self-contained HTML page that orbits the given point clouds in a browser (WebGL).

    Args:
        clouds: name -> xyz float [N, 3], world frame [m], z up. Non-finite points are dropped.
        trajectory: optional radar positions float [F, 3] [m], drawn as a red line.
        colors: optional name -> matplotlib colour ("#rrggbb", (r, g, b) in 0..1, "tab:blue") for
            "colour by cloud" and the legend; default a fixed palette.
        max_points: at most this many points per cloud are embedded (seeded random subsample, as in
            ``render_clouds``); the legend shows the full count. As in ``render_clouds`` the first cloud
            (put the ground truth first) frames the scene and points outside that box are left out.
    Returns the path written.
    """
    payload = viewer_payload(clouds, title, trajectory, colors, max_points)
    # JSON inside <script> must not contain "</script" or "<!--" (they would end or confuse the element):
    # writing every "<" as the JSON escape \u003c keeps the same strings and leaves none.
    data = json.dumps(payload, separators=(",", ":")).replace("<", "\\u003c")
    page = (_PAGE.replace("__TITLE__", html.escape(title or "millipcd point clouds"))
            .replace("__DATA__", data).replace("__SCRIPT__", _SCRIPT))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(page, encoding="utf-8")
    return path


# ---------------------------------------------------------------------------------------- the page

_PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>__TITLE__</title>
<meta name="viewport" content="width=device-width, initial-scale=1">
<style>
html,body{margin:0;height:100%;overflow:hidden;background:#2a2e34;color:#e6e6e6;font:13px system-ui,sans-serif}
#gl{position:absolute;left:0;top:0;width:100%;height:100%;display:block;touch-action:none}
#panel{position:absolute;top:10px;left:10px;background:rgba(16,18,23,.85);padding:10px 12px;border-radius:6px;
  max-width:320px;user-select:none}
#panel h1{font-size:14px;margin:0 0 8px;word-break:break-word}
.row{margin:5px 0}
.sw{display:inline-block;width:10px;height:10px;border-radius:2px;margin:0 4px;vertical-align:middle}
.n{color:#999}
#bar{display:inline-block;width:110px;height:9px;vertical-align:middle;margin:0 4px;border-radius:2px;
  background:linear-gradient(to right,#482475,#3b528b,#21918c,#5ec962,#fde725)}
#hint{color:#999;font-size:11px;margin-top:8px}
.label{position:absolute;transform:translate(-50%,8px);pointer-events:none;font-weight:600;
  text-shadow:0 0 4px #000,0 0 2px #000;white-space:nowrap}
#msg{position:absolute;top:40%;width:100%;text-align:center;font-size:16px}
</style></head><body>
<canvas id="gl"></canvas>
<div id="panel"><h1 id="title"></h1><div id="clouds"></div>
<div class="row" id="trajrow"><label><input type="checkbox" id="traj" checked>
  <span class="sw" style="background:#e8403a"></span>radar trajectory</label></div>
<div class="row">colour: <label><input type="radio" name="cm" value="0" checked>height</label>
  <label><input type="radio" name="cm" value="1">cloud</label></div>
<div class="row" id="heightrow"><span id="zlo"></span><span id="bar"></span><span id="zhi"></span></div>
<div class="row">layout: <label><input type="radio" name="lay" value="side" checked>side by side</label>
  <label><input type="radio" name="lay" value="over">overlaid</label></div>
<div class="row">point size <input type="range" id="size" min="1" max="8" step="0.5" value="2"
  style="vertical-align:middle"></div>
<div class="row"><button id="reset">reset view</button></div>
<div id="hint">drag: orbit &middot; right- or shift-drag: pan &middot; wheel: zoom</div></div>
<div id="labels"></div><div id="msg"></div>
<script id="data" type="application/json">__DATA__</script>
<script>
__SCRIPT__
</script></body></html>
"""

_SCRIPT = r""""use strict";
const D = JSON.parse(document.getElementById("data").textContent);
const body = document.body, errors = [];
function noteError(msg) { errors.push(String(msg)); body.dataset.errors = errors.length; body.dataset.errorText = errors.join(" | "); }
window.addEventListener("error", e => noteError(e.message));
window.addEventListener("unhandledrejection", e => noteError(e.reason));
const consoleError = console.error.bind(console);
console.error = (...a) => { noteError(a.join(" ")); consoleError(...a); };
body.dataset.errors = 0;

function decode(b64) {  // base64 -> Float32Array (little-endian, as written by numpy '<f4')
  const s = atob(b64), u = new Uint8Array(s.length);
  for (let i = 0; i < s.length; i++) u[i] = s.charCodeAt(i);
  return new Float32Array(u.buffer);
}

// ---- 4x4 matrices, column-major as WebGL wants them
const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
const norm = a => { const l = Math.hypot(a[0], a[1], a[2]) || 1; return [a[0] / l, a[1] / l, a[2] / l]; };
function perspective(fovy, aspect, near, far) {
  const f = 1 / Math.tan(fovy / 2), nf = 1 / (near - far);
  return [f / aspect, 0, 0, 0, 0, f, 0, 0, 0, 0, (far + near) * nf, -1, 0, 0, 2 * far * near * nf, 0];
}
function lookAt(eye, target, up) {
  const z = norm(sub(eye, target)), x = norm(cross(up, z)), y = cross(z, x);
  return [x[0], y[0], z[0], 0, x[1], y[1], z[1], 0, x[2], y[2], z[2], 0, -dot(x, eye), -dot(y, eye), -dot(z, eye), 1];
}
function mul(a, b) {
  const o = new Array(16);
  for (let c = 0; c < 4; c++) for (let r = 0; r < 4; r++) {
    let s = 0; for (let k = 0; k < 4; k++) s += a[k * 4 + r] * b[c * 4 + k]; o[c * 4 + r] = s;
  }
  return o;
}

// ---- WebGL: one program draws points (round, coloured by height or flat) and lines (flat)
const canvas = document.getElementById("gl");
const gl = canvas.getContext("webgl", {antialias: true});
const BG = [0.165, 0.18, 0.204];
const VIRIDIS_CSS = "linear-gradient(to top,#482475,#3b528b,#21918c,#5ec962,#fde725)";  // dark grey-blue: both ends of viridis stay visible
const VS = `attribute vec3 p; uniform mat4 mvp; uniform vec3 off, col; uniform float size, byHeight; uniform vec2 zr;
varying vec3 c;
vec3 viridis(float t) {  // polynomial fit of matplotlib's viridis
  const vec3 c0 = vec3(0.2777, 0.0054, 0.3341), c1 = vec3(0.1051, 1.4046, 1.3846), c2 = vec3(-0.3309, 0.2148, 0.0951);
  const vec3 c3 = vec3(-4.6342, -5.7991, -19.3324), c4 = vec3(6.2283, 14.1799, 56.6906);
  const vec3 c5 = vec3(4.7764, -13.7451, -65.3530), c6 = vec3(-5.4355, 4.6459, 26.3124);
  return c0 + t * (c1 + t * (c2 + t * (c3 + t * (c4 + t * (c5 + t * c6)))));
}
void main() {
  gl_Position = mvp * vec4(p + off, 1.0); gl_PointSize = size;
  c = byHeight > 0.5 ? viridis(0.1 + 0.9 * clamp((p.z - zr.x) / (zr.y - zr.x), 0.0, 1.0)) : col;  // skip the darkest purple
}`;
const FS = `precision mediump float; varying vec3 c; uniform float round, alpha;
void main() { vec2 d = gl_PointCoord - 0.5; if (round > 0.5 && dot(d, d) > 0.25) discard; gl_FragColor = vec4(c, alpha); }`;
function compile(type, src) {
  const s = gl.createShader(type); gl.shaderSource(s, src); gl.compileShader(s);
  if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
  return s;
}
function buffer(data) { const b = gl.createBuffer(); gl.bindBuffer(gl.ARRAY_BUFFER, b); gl.bufferData(gl.ARRAY_BUFFER, data, gl.STATIC_DRAW); return b; }

const ext = D.extent, gap = 0.15 * Math.max(ext[0], ext[1], ext[2]);
const clouds = D.clouds.map(c => ({...c, on: true, data: decode(c.xyz)}));
const traj = D.trajectory ? decode(D.trajectory) : null;
const half = [ext[0] / 2, ext[1] / 2, ext[2] / 2];
const corners = [[-1, -1], [1, -1], [1, 1], [-1, 1]];  // the floor outline of the scene box, as 4 lines
const floor = new Float32Array([0, 1, 1, 2, 2, 3, 3, 0].flatMap(k => [corners[k][0] * half[0], corners[k][1] * half[1], -half[2]]));
const state = {side: true, byHeight: 1, size: Math.max(0, ...clouds.map(c => c.shown)) < 5000 ? 3 : 2, traj: !!traj};
const opts = location.hash.slice(1).split(",");  // page.html#overlay,cloud starts overlaid, coloured by cloud
if (opts.includes("overlay")) state.side = false;
if (opts.includes("cloud")) state.byHeight = 0;
let cam, U, prog, firstFrame = true, pending = false;

function offset(i) {  // side by side along x, in list order (a hidden cloud keeps its place)
  return state.side ? [(i - (clouds.length - 1) / 2) * (ext[0] + gap), 0, 0] : [0, 0, 0];
}
function panelShift() {  // CSS pixels the scene moves right so that the control panel does not cover it
  const p = document.getElementById("panel"), pw = p ? p.offsetWidth + 20 : 0;
  return canvas.clientWidth > 2.2 * pw ? pw : 0;
}
function resetCamera() {
  const n = state.side ? clouds.length : 1, w = n * ext[0] + (n - 1) * gap;
  const r = 0.5 * Math.hypot(w, ext[1], ext[2]) || 1;
  const aspect = (canvas.clientWidth - panelShift()) / Math.max(1, canvas.clientHeight), fov = 35 * Math.PI / 180;
  const fit = Math.min(fov, 2 * Math.atan(Math.tan(fov / 2) * aspect));
  // Side by side the clouds are seen almost front-on, so they line up left to right; overlaid, from the
  // same corner as the PNG's perspective panels (matplotlib azim -60, elev 28).
  const yaw = (state.side && clouds.length > 1 ? -80 : -60) * Math.PI / 180;
  cam = {target: [0, 0, 0], yaw, pitch: 28 * Math.PI / 180, dist: (n > 1 ? 0.8 : 0.95) * r / Math.sin(fit / 2), fov};
}
function eye() {
  const cp = Math.cos(cam.pitch);
  return [0, 1, 2].map(k => cam.target[k] + cam.dist * [cp * Math.cos(cam.yaw), cp * Math.sin(cam.yaw), Math.sin(cam.pitch)][k]);
}
function matrix() {
  const aspect = canvas.width / Math.max(1, canvas.height);
  const m = mul(perspective(cam.fov, aspect, cam.dist / 100, cam.dist * 10), lookAt(eye(), cam.target, [0, 0, 1]));
  // centre the view in the area right of the panel: shift clip x by s * w (s in normalised device units)
  const s = panelShift() / Math.max(1, canvas.clientWidth);
  for (let c = 0; c < 4; c++) m[c * 4] += s * m[c * 4 + 3];
  return m;
}
function project(m, v) {  // world point -> CSS pixels (or null when behind the camera)
  const c = [0, 1, 2, 3].map(r => m[r] * v[0] + m[4 + r] * v[1] + m[8 + r] * v[2] + m[12 + r]);
  if (c[3] <= 0) return null;
  return [(c[0] / c[3] + 1) / 2 * canvas.clientWidth, (1 - c[1] / c[3]) / 2 * canvas.clientHeight];
}
function drawArray(buf, mode, count, off, col, byHeight, size, round, alpha = 1) {
  gl.bindBuffer(gl.ARRAY_BUFFER, buf);
  gl.vertexAttribPointer(U.p, 3, gl.FLOAT, false, 0, 0);
  gl.uniform3fv(U.off, off); gl.uniform3fv(U.col, col); gl.uniform1f(U.byHeight, byHeight);
  gl.uniform1f(U.size, size); gl.uniform1f(U.round, round); gl.uniform1f(U.alpha, alpha);
  if (alpha < 1) { gl.enable(gl.BLEND); gl.blendFunc(gl.SRC_ALPHA, gl.ONE_MINUS_SRC_ALPHA); gl.depthMask(false); }
  gl.drawArrays(mode, 0, count);
  if (alpha < 1) { gl.disable(gl.BLEND); gl.depthMask(true); }
}

function draw() {
  if (!cam) return;  // init failed; its error is already recorded
  const dpr = window.devicePixelRatio || 1;
  const w = Math.round(canvas.clientWidth * dpr), h = Math.round(canvas.clientHeight * dpr);
  if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
  gl.viewport(0, 0, w, h);
  gl.clearColor(BG[0], BG[1], BG[2], 1); gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
  const m = matrix();
  gl.uniformMatrix4fv(U.mvp, false, m);
  let drawn = 0, trajDone = false;
  const labels = document.getElementById("labels");
  labels.textContent = "";
  clouds.forEach((c, i) => {
    if (!c.on) return;
    const off = offset(i);
    drawArray(c.buf, gl.POINTS, c.shown, off, c.color, state.byHeight, state.size * dpr * (c.alpha < 1 ? 0.8 : 1), 1,
              c.alpha);
    drawn += c.shown;
    drawArray(floorBuf, gl.LINES, 8, off, [0.4, 0.43, 0.48], 0, 1, 0);
    if (state.traj && traj && !(trajDone && !state.side)) {
      drawArray(trajBuf, gl.LINE_STRIP, traj.length / 3, off, [0.91, 0.25, 0.23], 0, 1, 0);
      trajDone = true;
    }
    const at = state.side && project(m, [off[0], -half[1], -half[2]]);  // under the front floor edge
    if (at) {
      const el = document.createElement("div");
      el.className = "label"; el.textContent = c.name; el.style.left = at[0] + "px"; el.style.top = at[1] + "px";
      labels.appendChild(el);
    }
  });
  if (firstFrame) {  // a headless test reads these: did anything other than background reach the canvas?
    firstFrame = false;
    const px = new Uint8Array(w * h * 4);
    gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, px);
    const bg = BG.map(v => Math.round(v * 255));
    let lit = 0;
    for (let k = 0; k < px.length; k += 4)
      if (Math.abs(px[k] - bg[0]) + Math.abs(px[k + 1] - bg[1]) + Math.abs(px[k + 2] - bg[2]) > 12) lit++;
    body.dataset.litPixels = lit;
  }
  const err = gl.getError();
  if (err !== gl.NO_ERROR) noteError("WebGL error " + err);
  body.dataset.pointsDrawn = drawn;
  body.dataset.camera = JSON.stringify([cam.yaw, cam.pitch, cam.dist, ...cam.target].map(v => +v.toFixed(4)));
  body.dataset.status = "drawn";
}
function redraw() { if (!pending) { pending = true; requestAnimationFrame(() => { pending = false; draw(); }); } }

let floorBuf, trajBuf;
function init() {
  document.getElementById("title").textContent = D.title || "point clouds";
  if (!gl) {
    document.getElementById("msg").textContent = "WebGL is not available in this browser.";
    body.dataset.status = "no-webgl";
    return;
  }
  prog = gl.createProgram();
  gl.attachShader(prog, compile(gl.VERTEX_SHADER, VS)); gl.attachShader(prog, compile(gl.FRAGMENT_SHADER, FS));
  gl.linkProgram(prog);
  if (!gl.getProgramParameter(prog, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(prog));
  gl.useProgram(prog);
  U = {p: gl.getAttribLocation(prog, "p")};
  for (const n of ["mvp", "off", "col", "size", "byHeight", "zr", "round", "alpha"]) U[n] = gl.getUniformLocation(prog, n);
  gl.enableVertexAttribArray(U.p);
  gl.enable(gl.DEPTH_TEST);
  const zc = D.center[2];
  gl.uniform2f(U.zr, D.zrange[0] - zc, D.zrange[1] - zc);
  clouds.forEach(c => { c.buf = buffer(c.data); });
  floorBuf = buffer(floor);
  if (traj) trajBuf = buffer(traj); else document.getElementById("trajrow").style.display = "none";
  buildPanel();
  document.getElementById("size").value = state.size;
  document.querySelector(`input[name=lay][value=${state.side ? "side" : "over"}]`).checked = true;
  document.querySelector(`input[name=cm][value="${1 - state.byHeight}"]`).checked = true;
  document.getElementById("heightrow").style.visibility = state.byHeight ? "visible" : "hidden";
  resetCamera();
  draw();  // the first frame is drawn at once, so the page is complete when "load" fires
}

function buildPanel() {
  const box = document.getElementById("clouds");
  const hex = c => "#" + c.map(v => Math.round(v * 255).toString(16).padStart(2, "0")).join("");
  clouds.forEach(c => {
    const row = document.createElement("div"), label = document.createElement("label"), cb = document.createElement("input");
    row.className = "row"; cb.type = "checkbox"; cb.checked = true;
    cb.onchange = () => { c.on = cb.checked; redraw(); };
    const sw = document.createElement("span"); sw.className = "sw cloudsw"; sw.dataset.color = hex(c.color);
    const n = document.createElement("span"); n.className = "n";
    n.textContent = ` ${c.count.toLocaleString("en")} pts` + (c.shown < c.count ? ` (${c.shown.toLocaleString("en")} shown)` : "");
    label.append(cb, sw, c.name, n); row.appendChild(label); box.appendChild(row);
  });
  updateSwatches();
  document.getElementById("zlo").textContent = `z ${D.zrange[0].toFixed(2)} m`;
  document.getElementById("zhi").textContent = `${D.zrange[1].toFixed(2)} m`;
  document.getElementById("traj").onchange = e => { state.traj = e.target.checked; redraw(); };
  document.querySelectorAll("input[name=cm]").forEach(r => r.onchange = () => {
    state.byHeight = r.value === "0" ? 1 : 0;
    document.getElementById("heightrow").style.visibility = state.byHeight ? "visible" : "hidden";
    updateSwatches();
    redraw();
  });
  document.querySelectorAll("input[name=lay]").forEach(r => r.onchange = () => { state.side = r.value === "side"; resetCamera(); redraw(); });
  document.getElementById("size").oninput = e => { state.size = +e.target.value; redraw(); };
  document.getElementById("reset").onclick = () => { resetCamera(); redraw(); };
}

function updateSwatches() {  // the legend shows the colours on screen: the height scale, or each cloud's colour
  document.querySelectorAll(".cloudsw").forEach(sw => {
    sw.style.background = state.byHeight ? VIRIDIS_CSS : sw.dataset.color;
  });
}

// ---- mouse / touch: drag orbits, right- or shift-drag pans, wheel zooms
let drag = null;
canvas.addEventListener("contextmenu", e => e.preventDefault());
canvas.addEventListener("pointerdown", e => {
  drag = {x: e.clientX, y: e.clientY, pan: e.button === 2 || e.shiftKey};
  try { canvas.setPointerCapture(e.pointerId); } catch (_) { /* a synthetic event has no real pointer */ }
});
canvas.addEventListener("pointermove", e => {
  if (!drag || !cam) return;
  const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
  drag.x = e.clientX; drag.y = e.clientY;
  if (drag.pan) {
    const m = lookAt(eye(), cam.target, [0, 0, 1]), s = cam.dist * 2 * Math.tan(cam.fov / 2) / canvas.clientHeight;
    for (let k = 0; k < 3; k++) cam.target[k] += s * (-dx * m[k * 4] + dy * m[k * 4 + 1]);
  } else {
    cam.yaw -= dx * 0.008;
    cam.pitch = Math.max(-1.55, Math.min(1.55, cam.pitch + dy * 0.008));
  }
  redraw();
});
canvas.addEventListener("pointerup", () => { drag = null; });
canvas.addEventListener("wheel", e => { e.preventDefault(); if (cam) { cam.dist *= Math.exp(e.deltaY * 0.001); redraw(); } }, {passive: false});
window.addEventListener("resize", () => { resetCamera(); redraw(); });

try { init(); } catch (e) { noteError(e.message); throw e; }
"""

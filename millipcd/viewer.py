"""A self-contained interactive point-cloud page (one HTML file, vanilla WebGL, no network).

The loading behind ``millipcd view`` (PLY or capture files -> named clouds -> PNG and/or this page) is
:mod:`millipcd.view`; the headless-Chromium check of a page is :mod:`millipcd.testing.browser`.

The page embeds each cloud as a base64 little-endian Float32Array (xyz interleaved, metres, centred on the
scene so float32 keeps millimetres), with its SNR, intensity and frame attributes when it has them, and draws
it with a small WebGL renderer: orbit (drag), zoom (wheel), pan (right- or shift-drag), one checkbox per
cloud, colour by height, cloud, SNR, intensity or frame, side-by-side or overlaid, point size, a floor grid
and x/y/z axes for scale, the radar trajectory as a red line with the radar's field of view at the frame a
slider picks (the slider also hides the points of later frames). Every point is embedded (up to
``max_points`` per cloud) and the first view holds every cloud; points outside the room box (the first
cloud's) are magenta in height colouring and counted. docs/viewing.md describes the page. After each frame
it records what it drew on ``<body>``: ``data-status`` ("drawn" | "no-webgl"), ``data-points-drawn``,
``data-lit-pixels`` (first frame: pixels that differ from the background), ``data-points-outside-view``
(first frame: embedded points outside the drawing area), ``data-camera`` ([yaw, pitch, distance, target
xyz]) and ``data-errors`` (script errors seen) -- so a headless browser can check it.
"""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path

import numpy as np

from millipcd.viz import OUTSIDE_TOLERANCE, inside, scene_bounds

# Cloud colours for "colour by cloud" and the legend; red is left out because it marks the trajectory.
PALETTE = ["#4c9be8", "#f5a623", "#5cc98a", "#c678dd", "#e5c07b", "#56b6c2", "#d19a66", "#98c379"]


def _as_xyz(name, xyz) -> np.ndarray:
    """float64 [N, 3]; ValueError naming the cloud when the shape is wrong."""
    a = np.asarray(xyz, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"cloud {name!r}: expected an xyz array [N, 3], got shape {a.shape}")
    return a


def _split(name, value) -> tuple[np.ndarray, dict]:
    """(xyz float64 [N, 3], {attribute: float64 [N]}) of an xyz array or a PointCloud, non-finite rows dropped."""
    attrs = {k: np.asarray(v, dtype=np.float64) for k, v in getattr(value, "attributes", {}).items()
             if k in COLOR_ATTRIBUTES}
    xyz = _as_xyz(name, getattr(value, "xyz", value))
    ok = np.isfinite(xyz).all(axis=1)
    return xyz[ok], {k: v[ok] for k, v in attrs.items()}


def _rgb(color) -> list[float]:
    from matplotlib.colors import to_rgb

    return [round(float(c), 4) for c in to_rgb(color)]


def _b64(a: np.ndarray) -> str:
    return base64.b64encode(np.ascontiguousarray(a, dtype="<f4").tobytes()).decode("ascii")


GROUND_TRUTH_ALPHA = 0.3
# per-point attributes the page can colour by (PointCloud / PLY names): what the legend calls them
COLOR_ATTRIBUTES = {"snr_db": "SNR [dB]", "intensity": "intensity [dB]", "frame": "frame"}
RADAR_FOV_DEG = (60.0, 30.0)   # half-angles (azimuth, elevation) of the frustum drawn at the radar: the
                               # field of view of the simulated ground truth (SimConfig.gt_fov)


def _color_values(name: str, v: np.ndarray) -> np.ndarray:
    """What the colour scale shows: intensity in dB of its peak (it spans decades), the others as they are."""
    if name == "intensity":
        peak = np.max(np.abs(v)) if len(v) else 1.0
        return 20 * np.log10(np.maximum(np.abs(v), 1e-6 * (peak or 1.0)) / (peak or 1.0))
    return v


def viewer_payload(clouds: dict, title: str = "", trajectory=None, colors=None, max_points: int = 60000,
                   poses=None) -> dict:
    """The JSON object the page reads (see ``write_viewer_html``): positions centred on the box of all points
    (``viz.all_bounds``); the room box (``viz.scene_bounds`` of the first cloud) gives the height scale and
    marks the points outside it."""
    from millipcd.viz import all_bounds

    names = list(clouds)
    parts = [_split(n, clouds[n]) for n in names]
    arrays = [xyz for xyz, _ in parts]
    traj = None if trajectory is None else _as_xyz("trajectory", trajectory)
    traj = None if traj is None else traj[np.isfinite(traj).all(axis=1)]
    room_lo, room_hi = scene_bounds(arrays, traj)
    lo, hi = all_bounds(arrays, traj, room=[room_lo, room_hi])
    center = (lo + hi) / 2
    colors = dict(colors or {})
    entries = []
    for i, (name, (xyz, attrs)) in enumerate(zip(names, parts)):
        out_all = ~inside(xyz, room_lo - OUTSIDE_TOLERANCE, room_hi + OUTSIDE_TOLERANCE)
        pick = np.arange(len(xyz))
        if len(pick) > max_points:   # every point outside the room is kept (they are few, and what one looks for)
            rng = np.random.default_rng(i)
            outer, inner = np.flatnonzero(out_all), np.flatnonzero(~out_all)
            outer = outer if len(outer) <= max_points else rng.choice(outer, max_points, replace=False)
            pick = np.sort(np.r_[outer, rng.choice(inner, max_points - len(outer), replace=False)])
        shown = xyz[pick]
        outside = out_all[pick]
        values = {k: _color_values(k, v[pick]) for k, v in attrs.items()}
        entries.append({"name": str(name), "count": int(len(xyz)), "shown": int(len(shown)),
                        "outside": int(out_all.sum()),
                        "color": _rgb(colors.get(name, PALETTE[i % len(PALETTE)])),
                        # the ground truth is a dense surface: drawn as light, see-through points so that
                        # it does not read as an opaque box and the clouds inside it stay visible
                        "alpha": GROUND_TRUTH_ALPHA if "ground truth" in str(name).lower() else 1.0,
                        "xyz": _b64(shown - center), "out": _b64(outside.astype(np.float32)),
                        "attrs": {k: _b64(v) for k, v in values.items()},
                        "ranges": {k: [float(np.percentile(v, 2)), float(np.percentile(v, 98))] if len(v) else [0, 1]
                                   for k, v in values.items()}})
    axes = None
    if poses is not None:
        T = np.asarray(poses, dtype=np.float64).reshape(-1, 4, 4)
        axes = _b64(np.c_[T[:, :3, 3] - center, T[:, :3, 0], T[:, :3, 2]])   # position, boresight x, up z
    frames = max([len(traj) if traj is not None else 0]
                 + [int(np.max(a["frame"])) + 1 for _, a in parts if "frame" in a and len(a["frame"])])
    return {"title": title, "center": center.tolist(), "extent": (hi - lo).tolist(),
            "room": [(room_lo - center).tolist(), (room_hi - center).tolist()],
            "zrange": [float(room_lo[2]), float(room_hi[2])], "clouds": entries,
            "attributes": COLOR_ATTRIBUTES, "fov_deg": list(RADAR_FOV_DEG), "frames": int(frames),
            "poses": axes, "trajectory": None if traj is None or len(traj) < 2 else _b64(traj - center)}


def write_viewer_html(clouds: dict, path, title: str = "", trajectory=None, colors=None,
                      max_points: int = 60000, poses=None) -> Path:
    """Write one self-contained HTML page that orbits the given point clouds in a browser (WebGL).

    Args:
        clouds: name -> xyz float [N, 3] or a PointCloud (its snr_db, intensity and frame attributes become
            colour modes), world frame [m], z up. Non-finite points are dropped.
        trajectory: optional radar positions float [F, 3] [m], drawn as a red line.
        colors: optional name -> matplotlib colour ("#rrggbb", (r, g, b) in 0..1, "tab:blue") for
            "colour by cloud" and the legend; default a fixed palette.
        max_points: at most this many points per cloud are embedded (seeded random subsample, as in
            ``render_clouds``); the legend shows the full count. Every cloud is inside the first view; the
            first cloud's box is the room (height scale; points outside it are counted and drawn apart).
        poses: optional radar poses float [F, 4, 4] (world_T_radar) [m]: the radar and its field of view are
            drawn at the frame the page's frame slider picks.
    Returns the path written.
    """
    payload = viewer_payload(clouds, title, trajectory, colors, max_points, poses)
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
.axis{position:absolute;transform:translate(-50%,-50%);pointer-events:none;color:#bbb;font-size:11px}
#msg{position:absolute;top:40%;width:100%;text-align:center;font-size:16px}
</style></head><body>
<canvas id="gl"></canvas>
<div id="panel"><h1 id="title"></h1><div id="clouds"></div>
<div class="row" id="trajrow"><label><input type="checkbox" id="traj" checked>
  <span class="sw" style="background:#e8403a"></span>radar trajectory</label></div>
<div class="row">colour: <label><input type="radio" name="cm" value="height" checked>height</label>
  <label><input type="radio" name="cm" value="cloud">cloud</label>
  <span id="attrmodes"></span></div>
<div class="row" id="heightrow"><span id="zlo"></span><span id="bar"></span><span id="zhi"></span></div>
<div class="row" id="outrow"><span class="sw" style="background:#e040c8"></span>more than 0.3 m outside the room box
  (the first cloud's), in height colouring</div>
<div class="row" id="framerow">frame <input type="range" id="frame" min="0" value="0" style="vertical-align:middle">
  <span id="framelabel"></span></div>
<div class="row">scale: floor grid <span id="gridstep"></span>; axes x, y, z from the room's corner</div>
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
const decode1 = decode;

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
const VS = `attribute vec3 p; attribute float a, f, o; uniform mat4 mvp; uniform vec3 off, col;
uniform float size, mode, fmax; uniform vec2 zr, ar;
varying vec3 c; varying float keep;
vec3 viridis(float t) {  // polynomial fit of matplotlib's viridis
  const vec3 c0 = vec3(0.2777, 0.0054, 0.3341), c1 = vec3(0.1051, 1.4046, 1.3846), c2 = vec3(-0.3309, 0.2148, 0.0951);
  const vec3 c3 = vec3(-4.6342, -5.7991, -19.3324), c4 = vec3(6.2283, 14.1799, 56.6906);
  const vec3 c5 = vec3(4.7764, -13.7451, -65.3530), c6 = vec3(-5.4355, 4.6459, 26.3124);
  return c0 + t * (c1 + t * (c2 + t * (c3 + t * (c4 + t * (c5 + t * c6)))));
}
void main() {  // mode 0: height (outside the room box: magenta), 1: the cloud's colour, 2: attribute a on range ar
  gl_Position = mvp * vec4(p + off, 1.0); gl_PointSize = size;
  keep = f <= fmax ? 1.0 : 0.0;  // the frame slider: points of later frames are left out
  if (mode < 0.5)
    c = o > 0.5 ? vec3(0.878, 0.251, 0.784) : viridis(0.1 + 0.9 * clamp((p.z - zr.x) / (zr.y - zr.x), 0.0, 1.0));
  else if (mode < 1.5) c = col;
  else c = viridis(0.1 + 0.9 * clamp((a - ar.x) / max(1e-6, ar.y - ar.x), 0.0, 1.0));  // skip the darkest purple
}`;
const FS = `precision mediump float; varying vec3 c; varying float keep; uniform float round, alpha;
void main() { vec2 d = gl_PointCoord - 0.5; if (keep < 0.5 || (round > 0.5 && dot(d, d) > 0.25)) discard;
  gl_FragColor = vec4(c, alpha); }`;
function compile(type, src) {
  const s = gl.createShader(type); gl.shaderSource(s, src); gl.compileShader(s);
  if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
  return s;
}
function buffer(data) { const b = gl.createBuffer(); gl.bindBuffer(gl.ARRAY_BUFFER, b); gl.bufferData(gl.ARRAY_BUFFER, data, gl.STATIC_DRAW); return b; }

const ext = D.extent, gap = 0.15 * Math.max(ext[0], ext[1], ext[2]);
const clouds = D.clouds.map(c => ({...c, on: true, data: decode(c.xyz), outside: c.outside, out: decode(c.out),
  values: Object.fromEntries(Object.entries(c.attrs).map(([k, v]) => [k, decode1(v)]))}));
const traj = D.trajectory ? decode(D.trajectory) : null, poses = D.poses ? decode1(D.poses) : null;
const half = [ext[0] / 2, ext[1] / 2, ext[2] / 2], R0 = D.room[0], R1 = D.room[1];
// the scale: a floor grid over the room box every `step` metres (1 m for a room), and x/y/z arms of one step
const step = Math.pow(10, Math.floor(Math.log10(Math.max(R1[0] - R0[0], R1[1] - R0[1]) / 1.5)));
const grid = [];
for (let x = Math.ceil(R0[0] / step) * step; x <= R1[0] + 1e-9; x += step) grid.push(x, R0[1], R0[2], x, R1[1], R0[2]);
for (let y = Math.ceil(R0[1] / step) * step; y <= R1[1] + 1e-9; y += step) grid.push(R0[0], y, R0[2], R1[0], y, R0[2]);
const floor = new Float32Array([R0[0], R0[1], R0[2], R1[0], R0[1], R0[2], R1[0], R0[1], R0[2], R1[0], R1[1], R0[2],
  R1[0], R1[1], R0[2], R0[0], R1[1], R0[2], R0[0], R1[1], R0[2], R0[0], R0[1], R0[2], ...grid]);
const axes = new Float32Array([0, 1, 2].flatMap(k => [...R0, ...R0.map((v, j) => v + (j === k ? step : 0))]));
const modes = Object.keys(D.attributes).filter(k => clouds.some(c => k in c.values));
const state = {side: true, mode: "height", size: Math.max(0, ...clouds.map(c => c.shown)) < 5000 ? 3 : 2, traj: !!traj,
  frame: Math.max(0, D.frames - 1)};
const opts = location.hash.slice(1).split(",");  // page.html#overlay,cloud starts overlaid, coloured by cloud
if (opts.includes("overlay")) state.side = false;
for (const m of ["cloud", ...modes]) if (opts.includes(m)) state.mode = m;
const frameOpt = opts.find(o => o.startsWith("frame="));
if (frameOpt) state.frame = Math.min(D.frames - 1, Math.max(0, +frameOpt.slice(6)));
let cam, U, prog, firstFrame = true, pending = false;

function offset(i) {  // side by side along x, in list order (a hidden cloud keeps its place)
  return state.side ? [(i - (clouds.length - 1) / 2) * (ext[0] + gap), 0, 0] : [0, 0, 0];
}
function panelShift() {  // CSS pixels the scene moves right so that the control panel does not cover it
  const p = document.getElementById("panel"), pw = p ? p.offsetWidth + 20 : 0;
  return canvas.clientWidth > 2.2 * pw ? pw : 0;
}
function boxCorners() {  // corners of every drawn cloud's box (the box of all points) at its place
  const out = [];
  clouds.forEach((c, i) => {
    if (state.side || i === 0) {
      const off = offset(i);
      for (const sx of [-1, 1]) for (const sy of [-1, 1]) for (const sz of [-1, 1])
        out.push([off[0] + sx * half[0], off[1] + sy * half[1], off[2] + sz * half[2]]);
    }
  });
  return out;
}
function inView(m, v, margin) {  // is world point v inside the drawing area (right of the panel), less a margin?
  const q = project(m, v);
  if (!q) return false;
  const x0 = panelShift(), W = canvas.clientWidth, H = canvas.clientHeight;
  return q[0] >= x0 + margin && q[0] <= W - margin && q[1] >= margin && q[1] <= H - margin;
}
function resetCamera() {
  const n = state.side ? clouds.length : 1, w = n * ext[0] + (n - 1) * gap;
  const r = 0.5 * Math.hypot(w, ext[1], ext[2]) || 1;
  const aspect = (canvas.clientWidth - panelShift()) / Math.max(1, canvas.clientHeight), fov = 35 * Math.PI / 180;
  const fit = Math.min(fov, 2 * Math.atan(Math.tan(fov / 2) * aspect));
  // Side by side the clouds are seen almost front-on, so they line up left to right; overlaid, from the
  // same corner as the PNG's perspective panels (matplotlib azim -60, elev 28).
  const yaw = (state.side && clouds.length > 1 ? -80 : -60) * Math.PI / 180;
  cam = {target: [0, 0, 0], yaw, pitch: 28 * Math.PI / 180, dist: r / Math.sin(fit / 2), fov};
  // the bounding sphere always fits; come closer while every box corner stays in view (bisection)
  const corners = boxCorners(), far = cam.dist;
  let lo = 0.2 * far, hi = far;
  for (let k = 0; k < 30; k++) {
    cam.dist = (lo + hi) / 2;
    const m = matrix();
    if (corners.every(v => inView(m, v, 12))) hi = cam.dist; else lo = cam.dist;
  }
  cam.dist = hi;
}
function eye() {
  const cp = Math.cos(cam.pitch);
  return [0, 1, 2].map(k => cam.target[k] + cam.dist * [cp * Math.cos(cam.yaw), cp * Math.sin(cam.yaw), Math.sin(cam.pitch)][k]);
}
function matrix() {
  const aspect = canvas.clientWidth / Math.max(1, canvas.clientHeight);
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
function attrib(loc, buf, constant) {  // a per-point float attribute, or one value for every point
  if (buf) {
    gl.enableVertexAttribArray(loc); gl.bindBuffer(gl.ARRAY_BUFFER, buf);
    gl.vertexAttribPointer(loc, 1, gl.FLOAT, false, 0, 0);
  }
  else { gl.disableVertexAttribArray(loc); gl.vertexAttrib1f(loc, constant); }
}
function drawArray(buf, mode, count, off, col, colorMode, size, round, alpha = 1, bufs = {}) {
  attrib(U.a, bufs.a, 0); attrib(U.f, bufs.f, -1); attrib(U.o, bufs.o, 0);
  gl.uniform2fv(U.ar, bufs.ar || [0, 1]);
  gl.bindBuffer(gl.ARRAY_BUFFER, buf);
  gl.vertexAttribPointer(U.p, 3, gl.FLOAT, false, 0, 0);
  gl.uniform3fv(U.off, off); gl.uniform3fv(U.col, col); gl.uniform1f(U.mode, colorMode);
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
  gl.uniform1f(U.fmax, D.frames > 1 && state.frame < D.frames - 1 ? state.frame : 1e30);
  let drawn = 0, trajDone = false;
  const labels = document.getElementById("labels");
  labels.textContent = "";
  const label = (cls, text, at) => {
    if (!at) return;
    const el = document.createElement("div");
    el.className = cls; el.textContent = text; el.style.left = at[0] + "px"; el.style.top = at[1] + "px";
    labels.appendChild(el);
  };
  const frustum = radarFrustum();
  clouds.forEach((c, i) => {
    if (!c.on) return;
    const off = offset(i), attr = state.mode in c.values ? state.mode : null;
    const colorMode = state.mode === "height" ? 0 : attr ? 2 : 1;
    drawArray(c.buf, gl.POINTS, c.shown, off, c.color, colorMode, state.size * dpr * (c.alpha < 1 ? 0.8 : 1), 1,
              c.alpha, {a: attr && c.attrBufs[attr], ar: attr && c.ranges[attr], f: c.attrBufs.frame, o: c.outBuf});
    drawn += c.shown;
    if (!(trajDone && !state.side)) {
      drawArray(floorBuf, gl.LINES, floor.length / 3, off, [0.4, 0.43, 0.48], 1, 1, 0);
      drawArray(axesBuf, gl.LINES, 6, off, [0.85, 0.85, 0.85], 1, 1, 0);
      ["x", "y", "z"].forEach((n, k) =>
        label("axis", n, project(m, R0.map((v, j) => v + off[j] + (j === k ? 1.15 * step : 0)))));
    }
    if (state.traj && traj && !(trajDone && !state.side)) {
      drawArray(trajBuf, gl.LINE_STRIP, traj.length / 3, off, [0.91, 0.25, 0.23], 1, 1, 0);
      if (frustum) {
        gl.bindBuffer(gl.ARRAY_BUFFER, fovBuf); gl.bufferData(gl.ARRAY_BUFFER, frustum, gl.DYNAMIC_DRAW);
        drawArray(fovBuf, gl.LINES, frustum.length / 3, off, [1.0, 0.55, 0.5], 1, 1, 0);
      }
      trajDone = true;
    }
    if (state.side) label("label", c.name, project(m, [off[0], -half[1], -half[2]]));  // under the front floor edge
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
    // every embedded point of every cloud inside the drawing area (right of the panel) of this first view?
    let outside = 0;
    clouds.forEach((c, i) => {
      const off = offset(i);
      for (let k = 0; k < c.data.length; k += 3)
        if (!inView(m, [c.data[k] + off[0], c.data[k + 1] + off[1], c.data[k + 2] + off[2]], 0)) outside++;
    });
    body.dataset.pointsOutsideView = outside;
  }
  const err = gl.getError();
  if (err !== gl.NO_ERROR) noteError("WebGL error " + err);
  body.dataset.pointsDrawn = drawn;
  body.dataset.camera = JSON.stringify([cam.yaw, cam.pitch, cam.dist, ...cam.target].map(v => +v.toFixed(4)));
  body.dataset.status = "drawn";
}
function redraw() { if (!pending) { pending = true; requestAnimationFrame(() => { pending = false; draw(); }); } }

let floorBuf, trajBuf, axesBuf, fovBuf;
function radarFrustum() {  // lines of the radar's field of view (1 m deep) at the slider's frame, or null
  if (!poses || !state.traj) return null;
  const k = Math.min(state.frame, poses.length / 9 - 1), P = poses.subarray(9 * k, 9 * k + 9);
  const pos = [P[0], P[1], P[2]], bx = [P[3], P[4], P[5]], up = [P[6], P[7], P[8]], left = cross(up, bx);
  const ta = Math.tan(D.fov_deg[0] * Math.PI / 180), te = Math.tan(D.fov_deg[1] * Math.PI / 180);
  const c = [[1, 1], [1, -1], [-1, -1], [-1, 1]].map(([sa, se]) =>
    [0, 1, 2].map(j => pos[j] + bx[j] + sa * ta * left[j] + se * te * up[j]));  // the far rim, 1 m out
  const rays = c.flatMap(q => [...pos, ...q]), rim = [0, 1, 2, 3].flatMap(i => [...c[i], ...c[(i + 1) % 4]]);
  return new Float32Array([...rays, ...rim]);
}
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
  for (const n of ["a", "f", "o"]) U[n] = gl.getAttribLocation(prog, n);
  for (const n of ["mvp", "off", "col", "size", "mode", "zr", "ar", "fmax", "round", "alpha"])
    U[n] = gl.getUniformLocation(prog, n);
  gl.enableVertexAttribArray(U.p);
  gl.enable(gl.DEPTH_TEST);
  const zc = D.center[2];
  gl.uniform2f(U.zr, D.zrange[0] - zc, D.zrange[1] - zc);
  clouds.forEach(c => {
    c.buf = buffer(c.data); c.outBuf = buffer(c.out);
    c.attrBufs = Object.fromEntries(Object.entries(c.values).map(([k, v]) => [k, buffer(v)]));
  });
  floorBuf = buffer(floor); axesBuf = buffer(axes); fovBuf = gl.createBuffer();
  if (traj) trajBuf = buffer(traj); else document.getElementById("trajrow").style.display = "none";
  buildPanel();
  document.getElementById("size").value = state.size;
  document.querySelector(`input[name=lay][value=${state.side ? "side" : "over"}]`).checked = true;
  document.querySelector(`input[name=cm][value="${state.mode}"]`).checked = true;
  showScale();
  const w = canvas.clientWidth, h = canvas.clientHeight;  // the first fit needs the drawing buffer's size
  const dpr = window.devicePixelRatio || 1;
  canvas.width = Math.round(w * dpr); canvas.height = Math.round(h * dpr);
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
    const num = v => v.toLocaleString("en");
    n.textContent = ` ${num(c.count)} pts` + (c.shown < c.count ? ` (${num(c.shown)} shown)` : "")
      + (c.outside ? `, ${num(c.outside)} outside the room` : "");
    label.append(cb, sw, c.name, n); row.appendChild(label); box.appendChild(row);
  });
  const am = document.getElementById("attrmodes");
  modes.forEach(k => {
    const l = document.createElement("label"), r = document.createElement("input");
    r.type = "radio"; r.name = "cm"; r.value = k; l.append(r, D.attributes[k].split(" [")[0]); am.appendChild(l);
  });
  document.getElementById("gridstep").textContent = `${step >= 1 ? step.toFixed(0) : step} m`;
  const fr = document.getElementById("frame");
  fr.max = Math.max(0, D.frames - 1); fr.value = state.frame;
  document.getElementById("framerow").style.display = D.frames > 1 ? "" : "none";
  fr.oninput = e => { state.frame = +e.target.value; showScale(); redraw(); };
  document.getElementById("traj").onchange = e => { state.traj = e.target.checked; redraw(); };
  document.querySelectorAll("input[name=cm]").forEach(r => r.onchange = () => {
    state.mode = r.value;
    showScale();
    redraw();
  });
  document.querySelectorAll("input[name=lay]").forEach(r => r.onchange = () => { state.side = r.value === "side"; resetCamera(); redraw(); });
  document.getElementById("size").oninput = e => { state.size = +e.target.value; redraw(); };
  document.getElementById("reset").onclick = () => { resetCamera(); redraw(); };
}

function showScale() {  // the colour scale of the mode, the legend's swatches, the frame slider's label
  const attr = state.mode !== "height" && state.mode !== "cloud" ? state.mode : null;
  let lo = D.zrange[0], hi = D.zrange[1], unit = "z", tail = " m";
  if (attr) {
    const rs = clouds.filter(c => attr in c.ranges).map(c => c.ranges[attr]);
    lo = Math.min(...rs.map(r => r[0])); hi = Math.max(...rs.map(r => r[1]));
    clouds.forEach(c => { if (attr in c.ranges) c.ranges[attr] = [lo, hi]; });  // one scale for all clouds
    const [name, units] = D.attributes[attr].split(" [");  // "SNR [dB]" -> "SNR", " dB"
    unit = name; tail = units ? " " + units.replace("]", "") : "";
  }
  document.getElementById("heightrow").style.visibility = state.mode === "cloud" ? "hidden" : "visible";
  const showOut = state.mode === "height" && clouds.some(c => c.outside);
  document.getElementById("outrow").style.display = showOut ? "" : "none";
  document.getElementById("zlo").textContent = `${unit} ${lo.toFixed(attr === "frame" ? 0 : 2)}`;
  document.getElementById("zhi").textContent = `${hi.toFixed(attr === "frame" ? 0 : 2)}${tail}`;
  document.querySelectorAll(".cloudsw").forEach((sw, i) => {
    const flat = state.mode === "cloud" || (attr && !(attr in clouds[i].values));
    sw.style.background = flat ? sw.dataset.color : VIRIDIS_CSS;
  });
  const last = D.frames - 1;
  document.getElementById("framelabel").textContent =
    state.frame >= last ? `all ${D.frames}` : `up to ${state.frame} of ${last}`;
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

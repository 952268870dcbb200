"""``millipcd specularity``: what each kind of return puts in the coarse cloud (the paper's Section 3.2).

The same scan (trajectory, traces and noise are functions of the seed) is simulated four times with only
one class of paths synthesised (``SimConfig.paths``: specular, diffuse, through_wall, then all of them;
the classes are ``sim.fmcw.ReturnPaths.categories``) and each capture is imaged with the project's
pipeline (``millipcd.imaging.image_capture``, frame mode, as ``millipcd demo``). Per variant:

- points per frame;
- points per visible wall: coarse points within ``WALL_BAND`` of each wall's inner face (per frame),
  for the walls the scan saw (ground truth on them). Specular returns put at most about one point per wall and
  frame (the mirror point: "a wall as a single point"; none when it is out of view), diffuse returns spread over the wall;
- share of points outside the room (more than ``OUTSIDE_MARGIN`` behind a wall's inner face, under the floor
  or above the ceiling: what no one in the room sees), and of those the share on a real surface (within
  ``GHOST_DISTANCE`` of one: a return from behind a wall at its true range, e.g. a stud wall's back board or
  a cabinet behind it);
- share of ghosts by bounce order: a ghost is a point farther than ``GHOST_DISTANCE`` from every surface
  of the room (all meshes, inside or out); each point is attributed to the strongest traced path of its
  frame's keyframe at its range (within two range bins) and direction (within ``MATCH_ANGLE_DEG``), whose
  number of interactions is its bounce order ("unexplained": no such path, i.e. sidelobes and noise);
- path power shares (the all-paths run's ``sim/path_power``, by column).

Outputs in ``-o DIR``: the four captures, ``specularity.json`` (every figure), ``specularity.png``
(points per frame, per wall, outside the room, ghosts by order, power shares, and a top view of each
cloud) and ``report.md``.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

VARIANTS = ("specular", "diffuse", "through_wall", "all")
WALL_BAND = 0.15          # [m] a point this close to a wall's inner face is on that wall
OUTSIDE_MARGIN = 0.05     # [m] (about a range bin) beyond a wall's inner face, the floor or the ceiling: outside
GHOST_DISTANCE = 0.2      # [m] farther than this from every surface: a ghost
MATCH_ANGLE_DEG = 20.0    # direction tolerance when attributing a point to a path (the array's beamwidth)
SURFACE_SPACING = 0.03    # [m] samples of the room's surfaces for distances


def _surface_points(room, spacing: float = SURFACE_SPACING) -> np.ndarray:
    import trimesh

    pts = []
    for g, mesh in room.meshes.items():
        count = int(np.ceil(mesh.area / spacing ** 2))
        if count:
            p, _ = trimesh.sample.sample_surface_even(mesh, count, seed=0)
            pts.append(np.asarray(p))
    return np.concatenate(pts)


def _walls(room):
    """[(name, p0 [2], p1 [2])] inner faces of the floor polygon's edges (numbered as in scenes.builtin)."""
    poly = np.asarray(room.floor_polygon, float)
    return [(f"wall{i}", poly[i], poly[(i + 1) % len(poly)]) for i in range(len(poly))]


def _outside(room, xyz, band=OUTSIDE_MARGIN):
    from scenes.geometry import distance_to_segments, points_in_polygon

    poly = np.asarray(room.floor_polygon, float)
    inside = points_in_polygon(xyz[:, :2], poly)
    near = distance_to_segments(xyz[:, :2], poly, np.roll(poly, -1, axis=0)) <= band
    z_ok = (xyz[:, 2] >= -band) & (xyz[:, 2] <= room.height + band)
    return ~((inside | near) & z_ok)


class _PathLog:
    """The paths of each keyframe, reduced to what attribution needs (apparent range, direction, order, power)."""

    def __init__(self):
        self.blocks = {}

    def __call__(self, key, paths):
        from millipcd.radar import C

        first = paths.first - paths.origin
        u = first / np.maximum(np.linalg.norm(first, axis=1, keepdims=True), 1e-9)
        self.blocks[int(key)] = {"range": paths.tau * C / 2, "dir": u, "depth": paths.depth.astype(int),
                                 "power": np.abs(paths.a.astype(np.complex128)) ** 2,
                                 "origin": np.asarray(paths.origin, float)}


def _bounce_orders(cloud, keyframes, log: _PathLog, range_tol: float) -> np.ndarray:
    """int [N]: interactions of the strongest path that explains each point (0: none does)."""
    out = np.zeros(len(cloud.xyz), int)
    point_keys = keyframes[cloud.attributes["frame"]]
    cos_tol = np.cos(np.radians(MATCH_ANGLE_DEG))
    keys, inverse = np.unique(point_keys, return_inverse=True)
    for j, key in enumerate(keys):
        b = log.blocks.get(int(key))
        if b is None or len(b["range"]) == 0:
            continue
        sel = np.flatnonzero(inverse == j)
        d = cloud.xyz[sel] - b["origin"]
        r = np.linalg.norm(d, axis=1)
        u = d / np.maximum(r, 1e-9)[:, None]
        for chunk in np.array_split(np.arange(len(sel)), max(1, len(sel) // 2000)):
            ok = (np.abs(r[chunk, None] - b["range"][None]) <= range_tol) & (u[chunk] @ b["dir"].T >= cos_tol)
            score = np.where(ok, b["power"][None], -1.0)
            best = score.argmax(axis=1)
            found = score[np.arange(len(chunk)), best] >= 0
            out[sel[chunk[found]]] = b["depth"][best[found]]
    return out


def _variant_figures(room, cloud, frames: int, gt_points, surfaces_tree, keyframes, log, radar) -> dict:
    from scenes.geometry import distance_to_segments

    xyz = cloud.xyz
    n = len(xyz)
    per_frame = np.bincount(cloud.attributes["frame"], minlength=frames) if n else np.zeros(frames, int)
    walls = {}
    gt_xy = gt_points[:, :2] if gt_points is not None and len(gt_points) else np.zeros((0, 2))
    for name, a, b in _walls(room):
        seen = int((distance_to_segments(gt_xy, a[None], b[None]) < 0.05).sum()) if len(gt_xy) else 0
        on = int((distance_to_segments(xyz[:, :2], a[None], b[None]) <= WALL_BAND).sum()) if n else 0
        walls[name] = {"visible": seen > 0, "points": on, "points_per_frame": on / frames}
    visible = [w for w in walls.values() if w["visible"]]
    outside = _outside(room, xyz) if n else np.zeros(0, bool)
    dist = surfaces_tree.query(xyz)[0] if n else np.zeros(0)
    ghost = dist > GHOST_DISTANCE
    orders = _bounce_orders(cloud, keyframes, log, 2 * radar.range_resolution) if n else np.zeros(0, int)
    by_order = {}
    for label, m in (("1", orders == 1), ("2", orders == 2), ("3+", orders >= 3), ("unexplained", orders == 0)):
        by_order[label] = {"points": int(m.sum()), "ghosts": int((m & ghost).sum()),
                           "ghost_share": float((m & ghost).sum() / max(1, m.sum()))}
    share = lambda m: float(m.sum() / n) if n else 0.0  # noqa: E731
    return {"points": int(n), "points_per_frame": float(n / frames), "points_per_frame_series": per_frame.tolist(),
            "walls": walls,
            "points_per_visible_wall_per_frame": float(np.mean([w["points_per_frame"] for w in visible])) if visible else 0.0,
            "outside_share": share(outside),
            "outside_on_a_surface_share": float((outside & ~ghost).sum() / max(1, outside.sum())),
            "ghost_share": share(ghost), "ghosts_by_order": by_order}


def run_specularity(room_dir, out, seconds: float = 4.0, seed: int = 0, scan_wall: int | None = None,
                    num_loops: int = 2, progress: bool = True, echo=print, ideal_receiver: bool = False) -> dict:
    """Run the study of ``room_dir`` into folder ``out``; returns the figures written to specularity.json.

    ``ideal_receiver``: simulate without the receiver's impairments (``sim.receiver.Receiver.off()``: no
    leakage, static floor, DC, I/Q image; symmetric antenna pattern), so that every point comes from the
    propagation paths alone; by default the IWR6843ISK receiver model is on, as in every simulated scan."""
    import scenes
    from scipy.spatial import cKDTree

    from millipcd.capture import Capture
    from millipcd.imaging import image_capture
    from sim.fmcw import FrontEnd
    from sim.receiver import Receiver
    from sim.simulate import SimConfig, radar_for, simulate

    room_dir = Path(room_dir)
    room = scenes.load(room_dir)            # a bad ROOM_DIR: one-line ValueError / FileNotFoundError
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.time()
    surfaces = cKDTree(_surface_points(room))
    figures = {"room": room.name, "room_dir": str(room_dir.resolve()), "seconds": seconds, "seed": seed,
               "scan_wall": scan_wall, "receiver": "ideal" if ideal_receiver else "IWR6843ISK (sim.receiver defaults)",
               "variants": {}}
    front_end = FrontEnd(receiver=Receiver.off()) if ideal_receiver else FrontEnd()
    power_shares = None
    tops = {}
    for i, variant in enumerate(VARIANTS):
        cfg = SimConfig(seconds=seconds, seed=seed, num_loops=num_loops, paths=variant, scan_wall=scan_wall,
                        front_end=front_end)
        radar = radar_for(cfg)   # the same for every variant (they differ in paths only)
        path = out / f"{variant}.capture.h5"
        echo(f"[specularity] {i + 1}/{len(VARIANTS)} {variant}: simulate {seconds:g} s -> {path.name}")
        t0 = time.time()
        log = _PathLog()
        simulate(room_dir, path, cfg, overwrite=True, progress=progress, on_block=log)
        t_sim = time.time() - t0
        echo(f"[specularity] {i + 1}/{len(VARIANTS)} {variant}: image ({t_sim:.0f} s simulating)")
        with Capture(path) as cap:
            cloud = image_capture(cap, mode="frame", progress=progress)
            keyframes = cap.extras()["keyframe"]
            gt = cap.ground_truth
            frames = cap.num_frames
            if variant == "all":
                p = cap.path_stats("path_power")
                total = float(np.sum(p["total"]))
                power_shares = {c: float(np.sum(p[c]) / total) if total > 0 else 0.0
                                for c in ("specular", "diffuse", "through_wall")}
        f = _variant_figures(room, cloud, frames, gt, surfaces, keyframes, log, radar)
        f["simulate_s"] = round(t_sim, 1)
        tops[variant] = cloud.xyz[:, :2][:: max(1, len(cloud.xyz) // 4000)]
        figures["variants"][variant] = f
        echo(f"[specularity]   {f['points_per_frame']:.1f} points/frame, {f['points_per_visible_wall_per_frame']:.1f} "
             f"per visible wall and frame, {100 * f['outside_share']:.0f} % outside the room, "
             f"{100 * f['ghost_share']:.0f} % ghosts")
    figures["path_power_shares"] = power_shares
    figures["wall_s"] = round(time.time() - t_start, 1)
    (out / "specularity.json").write_text(json.dumps(figures, indent=1))
    _figure(room, figures, tops, out / "specularity.png")
    (out / "report.md").write_text(report_text(figures))
    echo(f"[specularity] -> {out / 'report.md'}, {out / 'specularity.json'}, {out / 'specularity.png'} "
         f"({figures['wall_s']:.0f} s)")
    return figures


def _figure(room, figures, tops, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    v = figures["variants"]
    colors = {"specular": "tab:blue", "diffuse": "tab:orange", "through_wall": "tab:green", "all": "k"}
    fig, ax = plt.subplots(2, 4, figsize=(20, 9))
    a = ax[0, 0]
    for name in VARIANTS:
        a.plot(v[name]["points_per_frame_series"], color=colors[name], label=name, lw=1)
    a.set(title="points per frame", xlabel="frame", ylabel="points")
    a.legend(fontsize=8)
    a = ax[0, 1]
    walls = [w for w in v["all"]["walls"] if v["all"]["walls"][w]["visible"]] or list(v["all"]["walls"])
    x = np.arange(len(walls))
    for k, name in enumerate(VARIANTS):
        a.bar(x + 0.2 * k - 0.3, [v[name]["walls"][w]["points_per_frame"] for w in walls], 0.2,
              color=colors[name], label=name)
    a.set(title="points per frame on each visible wall", xticks=x, xticklabels=walls, ylabel="points / frame")
    a = ax[0, 2]
    x = np.arange(len(VARIANTS))
    a.bar(x - 0.2, [100 * v[n]["outside_share"] for n in VARIANTS], 0.4, label="outside the room", color="tab:red")
    a.bar(x + 0.2, [100 * v[n]["ghost_share"] for n in VARIANTS], 0.4, label="ghosts (off every surface)",
          color="tab:gray")
    a.set(title="share of points", xticks=x, xticklabels=VARIANTS, ylabel="%")
    a.legend(fontsize=8)
    a = ax[0, 3]
    bottom = np.zeros(len(VARIANTS))
    for label, c in (("1", "tab:blue"), ("2", "tab:orange"), ("3+", "tab:green"), ("unexplained", "tab:gray")):
        g = np.array([v[n]["ghosts_by_order"][label]["ghosts"] / max(1, v[n]["points"]) * 100 for n in VARIANTS])
        a.bar(x, g, bottom=bottom, color=c, label=f"order {label}")
        bottom += g
    a.set(title="ghosts by bounce order (% of points)", xticks=x, xticklabels=VARIANTS, ylabel="%")
    a.legend(fontsize=8)
    poly = np.vstack([room.floor_polygon, room.floor_polygon[:1]])
    for k, name in enumerate(VARIANTS[:3]):
        a = ax[1, k]
        t = np.asarray(tops[name]).reshape(-1, 2)
        a.plot(poly[:, 0], poly[:, 1], "k-", lw=1)
        if len(t):
            a.scatter(t[:, 0], t[:, 1], s=2, color=colors[name])
        a.set(title=f"{name} only: top view ({v[name]['points']} points)", aspect="equal", xlabel="x [m]",
              ylabel="y [m]")
    a = ax[1, 3]
    ps = figures["path_power_shares"] or {}
    a.bar(list(ps), [100 * s for s in ps.values()], color=[colors[c] for c in ps])
    a.set(title="path power shares (all paths, isotropic)", ylabel="%", yscale="log")
    fig.suptitle(f"{figures['room']}: {figures['seconds']:g} s scan, seed {figures['seed']}")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def report_text(f: dict) -> str:
    v = f["variants"]
    lines = [f"# Specularity study: {f['room']}", "",
             f"Scan: {f['seconds']:g} s, seed {f['seed']}" + (f", facing wall {f['scan_wall']}" if f["scan_wall"] is not None
                                                               else ", free-hand walk")
             + f", receiver {f.get('receiver', 'IWR6843ISK (sim.receiver defaults)')}"
             + ". The same scan simulated with one class of paths at a time, imaged in frame mode "
               "(`millipcd.workflows.specularity`; figures in specularity.json, picture specularity.png).", "",
             "| paths | points/frame | per visible wall and frame | outside the room | of those on a real surface "
             "| ghosts | ghosts of order 1 / 2 / 3+ / unexplained |", "|---|---|---|---|---|---|---|"]
    for n in VARIANTS:
        x = v[n]
        g = x["ghosts_by_order"]
        lines.append(f"| {n} | {x['points_per_frame']:.1f} | {x['points_per_visible_wall_per_frame']:.1f} | "
                     f"{100 * x['outside_share']:.1f} % | {100 * x['outside_on_a_surface_share']:.0f} % | "
                     f"{100 * x['ghost_share']:.1f} % | "
                     + " / ".join(str(g[k]["ghosts"]) for k in ("1", "2", "3+", "unexplained")) + " |")
    ps = f.get("path_power_shares") or {}
    lines += ["", "Path power shares (all paths; sum |a|^2, isotropic antennas): "
              + ", ".join(f"{k} {100 * s:.2g} %" for k, s in ps.items()), ""]
    s, d, t = v["specular"], v["diffuse"], v["through_wall"]
    lines.append(f"- Specular returns alone give {s['points_per_visible_wall_per_frame']:.1f} points per visible wall "
                 f"and frame against {d['points_per_visible_wall_per_frame']:.1f} for diffuse scatter (a wall seen "
                 "specularly gives at most its mirror point per frame; a wall whose mirror point is out of view, none).")
    lines.append(f"- Through-wall returns alone: {100 * t['outside_share']:.0f} % of their points lie outside the room, "
                 f"{100 * t['outside_on_a_surface_share']:.0f} % of those on a real surface behind a wall (points of "
                 "objects the room's ground truth does not hold: ghosts for a map of the room).")
    lines.append("- Ghost orders: each point is attributed to the strongest traced path of its keyframe at its range "
                 f"and direction (within two range bins and {MATCH_ANGLE_DEG:g} deg); 'unexplained' points match no "
                 "path (sidelobes, noise).")
    return "\n".join(lines) + "\n"

"""Pictures of point clouds (matplotlib, headless): one column per cloud, a perspective view (the same camera
for all) above a top view, colour = height on one shared scale, the radar trajectory in red.

Every point is drawn and the axes fit all clouds. The room box is the FIRST cloud's (put the ground truth
first; ``scene_bounds``): it sets the height scale, and points outside it (ghosts, clutter past the walls)
are drawn in their own colour and counted in each panel's legend.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

TRAJECTORY_COLOR = "#e8403a"


def _subsample(xyz, n, seed=0):
    """At most ``n`` rows of ``xyz [N, 3]``, a seeded random subset (deterministic)."""
    if len(xyz) <= n:
        return xyz
    return xyz[np.random.default_rng(seed).choice(len(xyz), n, replace=False)]


def scene_bounds(clouds: list, trajectory=None, margin: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) float64 [3] [m] of the view: the 0.5/99.5 percentiles of the first non-empty cloud (stray
    points don't shrink the view), widened to hold the trajectory, plus ``margin`` x the largest extent.
    A flat or empty scene gets at least 1 mm of extent per axis."""
    pts = [np.asarray(c, dtype=np.float64).reshape(-1, 3) for c in clouds]
    pts = [c[np.isfinite(c).all(axis=1)] for c in pts]
    first = next((c for c in pts if len(c)), None)
    traj = None if trajectory is None else np.asarray(trajectory, dtype=np.float64).reshape(-1, 3)
    if first is None and (traj is None or not len(traj)):
        return np.zeros(3), np.full(3, 1e-3)
    if first is not None:
        lo, hi = np.percentile(first, 0.5, axis=0), np.percentile(first, 99.5, axis=0)
    else:
        lo, hi = traj.min(0), traj.max(0)
    if traj is not None and len(traj):
        lo, hi = np.minimum(lo, traj.min(0)), np.maximum(hi, traj.max(0))
    pad = margin * (hi - lo).max()
    lo, hi = lo - pad, hi + pad
    return lo, np.maximum(hi, lo + 1e-3)


def all_bounds(clouds: list, trajectory=None, room=None, margin: float = 0.03) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) float64 [3] [m] holding every finite point of ``clouds``, the trajectory and the ``room`` box
    (lo, hi), plus ``margin`` x the largest extent: the view that shows everything."""
    pts = [np.asarray(c, dtype=np.float64).reshape(-1, 3) for c in clouds]
    if trajectory is not None:
        pts.append(np.asarray(trajectory, dtype=np.float64).reshape(-1, 3))
    if room is not None:
        pts.append(np.asarray(room, dtype=np.float64).reshape(-1, 3))
    pts = [c[np.isfinite(c).all(axis=1)] for c in pts]
    pts = np.concatenate([c for c in pts if len(c)] or [np.zeros((1, 3))])
    lo, hi = pts.min(0), pts.max(0)
    pad = margin * (hi - lo).max()
    return lo - pad, np.maximum(hi + pad, lo - pad + 1e-3)


OUTSIDE_COLOR = "#e040c8"   # points outside the room box (magenta: neither viridis nor the trajectory's red)
# [m] a point counts as outside only this far past the room box: a wall's own echoes scatter a few range bins
# around its face; a ghost behind a mirror lies metres beyond it
OUTSIDE_TOLERANCE = 0.3


def inside(xyz: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """bool [N]: finite rows of ``xyz [N, 3]`` within the box [lo, hi]."""
    return np.isfinite(xyz).all(axis=1) & (xyz >= lo).all(axis=1) & (xyz <= hi).all(axis=1)


def render_clouds(clouds: dict, path, title: str = "", max_points: int = 20000, trajectory=None,
                  elev: float = 28.0, azim: float = -60.0) -> Path:
    """Write a PNG with one column per cloud: a perspective view (same camera for all) and a top view.

    Args:
        clouds: name -> xyz float [N, 3] (world frame, metres, z up); colour encodes height. The first cloud
            is the room box (see the module docstring); every point is drawn.
        path: the PNG to write (folders are created).
        max_points: at most this many points per cloud are drawn (seeded random subsample; the points outside
            the room box are all drawn, they are few and the point of looking).
        trajectory: optional float [F, 3] radar positions [m], drawn in red in every view (start: a dot).
        elev, azim: camera of the perspective views [degrees], as matplotlib's ``view_init``.
    The top view leaves out points above 90 % of the room's height, so a ceiling does not hide the floor plan.
    Returns the path written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(clouds)
    arrays = [np.asarray(getattr(clouds[n], "xyz", clouds[n]), dtype=np.float64).reshape(-1, 3) for n in names]
    arrays = [a[np.isfinite(a).all(axis=1)] for a in arrays]   # a PointCloud is drawn by its xyz
    traj = None if trajectory is None or not len(trajectory) else np.asarray(trajectory, dtype=np.float64).reshape(-1, 3)
    room_lo, room_hi = scene_bounds(arrays, traj)
    lo, hi = all_bounds(arrays, traj, room=[room_lo, room_hi])
    z_cut = room_lo[2] + 0.9 * (room_hi[2] - room_lo[2])
    norm = matplotlib.colors.Normalize(room_lo[2], room_hi[2])
    ncol = max(1, len(names))
    fig = plt.figure(figsize=(4.2 * ncol + 1.0, 8.0))
    # the colour bar is a narrow column of its own; savefig's tight box keeps every label inside the PNG
    outer = fig.add_gridspec(1, 2, width_ratios=[ncol, 0.05], left=0.06, right=0.93, top=0.9 if title else 0.95,
                             bottom=0.06, wspace=0.04)
    grid = outer[0, 0].subgridspec(2, ncol, height_ratios=[1.1, 1], wspace=0.22, hspace=0.14)
    box = np.array([[room_lo[0], room_lo[1]], [room_hi[0], room_lo[1]], [room_hi[0], room_hi[1]],
                    [room_lo[0], room_hi[1]], [room_lo[0], room_lo[1]]])
    for i, (name, xyz) in enumerate(zip(names, arrays)):
        keep = inside(xyz, room_lo - OUTSIDE_TOLERANCE, room_hi + OUTSIDE_TOLERANCE)
        shown = _subsample(xyz[keep], max_points, seed=i)
        out_pts = xyz[~keep]
        size = float(np.clip(90 / np.sqrt(max(len(shown), 1)), 0.4, 4.0))  # sparse clouds get bigger dots
        out_size = max(size, 1.0)
        ax = fig.add_subplot(grid[0, i], projection="3d")
        ax.scatter(shown[:, 0], shown[:, 1], shown[:, 2], c=shown[:, 2], cmap="viridis", norm=norm, s=size,
                   linewidths=0, depthshade=False)
        if len(out_pts):
            ax.scatter(out_pts[:, 0], out_pts[:, 1], out_pts[:, 2], color=OUTSIDE_COLOR, s=out_size, linewidths=0,
                       depthshade=False)
        if traj is not None:
            ax.plot(traj[:, 0], traj[:, 1], traj[:, 2], color=TRAJECTORY_COLOR, lw=1.2)
            ax.scatter(*traj[0], color=TRAJECTORY_COLOR, s=14)
        ax.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), zlim=(lo[2], hi[2]))
        ax.set_box_aspect(hi - lo)  # equal axes: a metre is a metre in every direction
        ax.view_init(elev=elev, azim=azim)
        for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
            axis.set_pane_color((0.96, 0.96, 0.97, 1.0))
            axis._axinfo["grid"]["linewidth"] = 0.3
        ax.set_title(f"{name}\n{len(xyz):,} points", fontsize=10)
        ax.tick_params(labelsize=6, pad=0)
        for set_label, axis_name in ((ax.set_xlabel, "x"), (ax.set_ylabel, "y"), (ax.set_zlabel, "z")):
            set_label(f"{axis_name} [m]", fontsize=7, labelpad=-2)

        top = fig.add_subplot(grid[1, i])
        below = shown[shown[:, 2] < z_cut]
        below = below[np.argsort(below[:, 2], kind="stable")]  # higher points last: walls stay visible
        top.scatter(below[:, 0], below[:, 1], c=below[:, 2], cmap="viridis", norm=norm, s=size * 0.8,
                    linewidths=0)
        top.plot(box[:, 0], box[:, 1], color="0.55", lw=0.7, ls="--", label="room box")
        top.scatter(out_pts[:, 0], out_pts[:, 1], color=OUTSIDE_COLOR, s=out_size * 0.8, linewidths=0,
                    label=f"{len(out_pts):,} > {OUTSIDE_TOLERANCE:g} m outside the room box")
        if traj is not None:
            top.plot(traj[:, 0], traj[:, 1], color=TRAJECTORY_COLOR, lw=1.2, label="radar path")
            top.scatter(traj[0, 0], traj[0, 1], color=TRAJECTORY_COLOR, s=14, label="start")
        top.legend(fontsize=6.5, loc="upper right", framealpha=0.8, markerscale=2)
        top.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), aspect="equal")
        top.set_title(f"top view (room below z {z_cut:.2f} m)", fontsize=9)
        top.set_xlabel("x [m]", fontsize=8)
        top.set_ylabel("y [m]", fontsize=8)
        top.tick_params(labelsize=6)
    bar = fig.colorbar(matplotlib.cm.ScalarMappable(norm=norm, cmap="viridis"), cax=fig.add_subplot(outer[0, 1]))
    bar.set_label("height z [m] (room box)", fontsize=8)
    bar.ax.tick_params(labelsize=7)
    if title:
        fig.suptitle(title, fontsize=12)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight", pad_inches=0.15)
    plt.close(fig)
    return path

"""The camera-to-radar offset: the depth cloud moved to where it best explains the radar's coarse points, or
left at the stated zero offset when the registration does not determine it."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from millipcd.workflows.real_grid.depth import crop, depth_points, voxel_downsample
from millipcd.workflows.real_grid.recording import FOV_DEG, R_MAX, R_MIN

# bounds of the camera-to-radar offset search [m]: a plausible few centimetres ("the camera sat next to the
# radar"). Wider bounds do not help: the radar's strongest returns (the chair's seat mechanism, the wall
# under the TV, the TV, which has no valid depth) are not the surfaces the camera sees, and the cost over
# +-0.3 m is flat within 10 % (docs/real_grid_scan.md)
OFFSET_BOUNDS = {"x": (-0.05, 0.05), "y": (-0.05, 0.05), "z": (-0.05, 0.05)}
MIN_REGISTRATION_GAIN = 0.05


def register_offset(radar_points, depth_cloud, bounds=OFFSET_BOUNDS, step: float = 0.01, cap: float = 0.3,
                    weights=None) -> tuple[np.ndarray, dict]:
    """Camera-to-radar offset t [3] [m] (p_radar = p_camera_axes + t) minimising the mean distance from the
    radar points [N, 3] to the (offset, cropped) depth cloud [M, 3], each distance capped at ``cap`` [m]
    (robust to radar points with no depth counterpart); exhaustive search on a ``step`` grid within
    ``bounds``. Translation only: the camera is taken to look along the radar's boresight.
    Returns (t, info: cost at t, cost at zero offset, the grid)."""
    q = np.asarray(radar_points, dtype=np.float64)
    w = np.ones(len(q)) if weights is None else np.asarray(weights, dtype=np.float64)
    w = w / w.sum()
    tree = cKDTree(np.asarray(depth_cloud, dtype=np.float64))
    axes = [np.round(np.arange(lo, hi + step / 2, step), 6) for lo, hi in (bounds["x"], bounds["y"], bounds["z"])]
    best, best_cost = None, np.inf
    costs = {}
    for tx in axes[0]:
        for ty in axes[1]:
            for tz in axes[2]:
                t = np.array([tx, ty, tz])
                d = tree.query(q - t, distance_upper_bound=cap)[0]
                c = float(np.sum(w * np.minimum(d, cap)))
                costs[(tx, ty, tz)] = c
                if c < best_cost:
                    best, best_cost = t, c
    zero = float(np.sum(w * np.minimum(tree.query(q, distance_upper_bound=cap)[0], cap)))
    at_bound = [k for k, (v, (lo, hi)) in enumerate(zip(best, (bounds["x"], bounds["y"], bounds["z"])))
                if np.isclose(v, lo) or np.isclose(v, hi)]
    return best, {"cost_m": round(best_cost, 4), "cost_at_zero_offset_m": round(zero, 4), "step_m": step,
                  "cap_m": cap, "bounds_m": {k: list(v) for k, v in bounds.items()},
                  "at_bound_axes": ["xyz"[k] for k in at_bound]}


def choose_offset(offset, info, min_gain: float = MIN_REGISTRATION_GAIN) -> tuple[np.ndarray, dict]:
    """The registered offset if it is determined: it lowers the cost by at least ``min_gain`` (relative) and
    lies inside the bounds, not on them; otherwise the stated offset 0 (camera at the array centre), with
    the reason in ``info["used"]``."""
    info = dict(info)
    gain = 1 - info["cost_m"] / max(info["cost_at_zero_offset_m"], 1e-12)
    info["relative_gain"] = round(gain, 4)
    info["estimated_m"] = [round(float(v), 3) for v in offset]
    if gain >= min_gain and not info["at_bound_axes"]:
        info["used"] = "registered"
        return np.asarray(offset, dtype=np.float64), info
    where = "at the bound on " + ",".join(info["at_bound_axes"]) if info["at_bound_axes"] else "inside the bounds"
    info["used"] = f"stated 0 (registration not determined: cost {gain:.1%} below the zero offset's, {where})"
    return np.zeros(3), info


def registered_depth(recording, coarse) -> tuple[np.ndarray, np.ndarray, dict]:
    """The depth ground truth in the radar frame: the offset registered (weighted by intensity) from the coarse
    PointCloud to the depth points in a view 5 deg and 0.2 m wider than the crop's, then the depth points moved
    by it, cropped and thinned to 2 cm. Returns (depth float64 [M, 3] [m], offset [3] [m], the registration's
    info)."""
    raw, _ = depth_points(recording)
    near = voxel_downsample(crop(raw, fov=(FOV_DEG[0] + 5, FOV_DEG[1] + 5), r_min=R_MIN - 0.2, r_max=R_MAX + 0.2))
    offset, info = choose_offset(*register_offset(coarse.xyz, near, weights=coarse.intensity))
    return voxel_downsample(crop(raw + offset)), offset, info

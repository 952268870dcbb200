"""Layout stage: the room's floor and ceiling planes added to a reconstructed cloud, from radar cues only.

The network draws the surfaces that echo (walls, furniture); floors and ceilings, seen at grazing angles,
echo little and are mostly missing. This stage places them:

1. **Heights** (:func:`estimate_heights`). The floor is taken at ``path_height - hand_height`` (the radar
   is carried at a steady hand height above the floor) unless a known floor height is given (e.g. a
   phone's AR floor plane). The ceiling is the upper edge of the drawn points' height distribution: a
   high percentile of the z of the points far enough from the path that the elevation field of view
   reaches above the ceiling; it is clamped to at least ``floor + min_room_height``.
2. **Extent** (:func:`plane_points`). A cell of the plane is kept when some pose sees it: it lies in that
   pose's field of view within ``max_range`` (:func:`millipcd.radar.in_field_of_view`, the test that
   crops the ground truth), the horizontal line from the pose to it crosses no drawn wall (the drawn
   points between floor and ceiling, rasterised in x-y: a cell with as many points as the
   ``wall_percentile``-th percentile of the cells with points, and at least ``wall_min_points``), and
   it lies inside the 2-D convex hull of the drawn walls (a wall the network missed does not let the
   plane run on to the field of view's end).
3. Points on a regular x-y grid of ``spacing`` (the output's fusion voxel), at the plane's height.

Units: metres, world frame (+z up) throughout.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, Delaunay, QhullError, cKDTree

from millipcd.radar import FIELD_OF_VIEW_DEG, in_field_of_view


@dataclass(frozen=True)
class LayoutConfig:
    spacing: float = 0.03            # [m] x-y spacing of the added points (the fusion voxel)
    max_range: float = 5.0           # [m] a pose sees a plane point within this distance (the ground truth's crop)
    hand_height: float = 1.3         # [m] radar above the floor when carried (the middle of 1.0-1.6 m)
    ceiling_percentile: float = 99.0  # of the z of the drawn points far from the path
    ceiling_min_distance: float = 2.5  # [m] x-y distance from the path of the points that bound the ceiling
    min_room_height: float = 2.2     # [m] the ceiling is at least this far above the floor
    wall_cell: float = 0.10          # [m] x-y raster of the drawn walls
    wall_margin: float = 0.30        # [m] a wall point lies this far inside (floor, ceiling)
    wall_min_points: int = 4         # drawn points in a raster cell that make it a wall, at least
    wall_percentile: float = 75.0    # and at least this percentile of the counts of the cells with points
    hull: bool = True                # clip the planes to the walls' convex hull
    pose_step: int = 10              # use every pose_step-th pose (a handheld scan moves little in 10 frames)
    floor: bool = True
    ceiling: bool = False            # the ceiling estimate missed by up to 0.8 m on held-out scans (docs/layout.md)


def _as_points(x, name: str) -> np.ndarray:
    x = np.asarray(x, np.float64).reshape(-1, 3)
    if not np.all(np.isfinite(x)):
        raise ValueError(f"layout: {name} has non-finite points")
    return x


def estimate_heights(drawn, positions, cfg: LayoutConfig = LayoutConfig(),
                     floor_height: float | None = None) -> tuple[float, float, dict]:
    """``(floor_z, ceiling_z, info)`` [m] of a scan.

    ``drawn``: float [N, 3] reconstructed (and coarse) points; ``positions``: float [F, 3] radar path;
    ``floor_height``: a known floor z (then only the ceiling is estimated). ``info`` says which cue set each.
    """
    drawn, positions = _as_points(drawn, "drawn points"), _as_points(positions, "radar positions")
    if len(positions) == 0:
        raise ValueError("layout: no radar positions")
    if floor_height is not None:
        floor, floor_cue = float(floor_height), "given"
    else:
        floor, floor_cue = float(np.median(positions[:, 2]) - cfg.hand_height), "path height"
    far = np.zeros(len(drawn), bool)
    if len(drawn):
        far = cKDTree(positions[:, :2]).query(drawn[:, :2])[0] >= cfg.ceiling_min_distance
    if far.sum() >= 20:
        ceiling, ceiling_cue = float(np.percentile(drawn[far, 2], cfg.ceiling_percentile)), "drawn points"
    else:
        ceiling, ceiling_cue = -np.inf, "none"
    if ceiling < floor + cfg.min_room_height:
        ceiling, ceiling_cue = floor + cfg.min_room_height, ceiling_cue + " (raised to the minimum room height)"
    return floor, ceiling, {"floor_cue": floor_cue, "ceiling_cue": ceiling_cue}


def _hull_mask(walls_xy: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """bool [M]: ``xy [M, 2]`` inside the convex hull of ``walls_xy [K, 2]`` (all False when degenerate)."""
    if len(walls_xy) < 3:
        return np.zeros(len(xy), bool)
    try:
        hull = walls_xy[ConvexHull(walls_xy).vertices]
        return Delaunay(hull).find_simplex(xy) >= 0
    except QhullError:   # collinear walls: no area
        return np.zeros(len(xy), bool)


def _free_space(occ: np.ndarray, lo: np.ndarray, cell: float, origin: np.ndarray, max_range: float) -> np.ndarray:
    """bool like ``occ [X, Y]``: raster cells reached from ``origin [2]`` along a straight line, within
    ``max_range``, before (and including) the first wall cell."""
    n_az = int(np.ceil(2 * np.pi * max_range / cell))
    az = np.linspace(0, 2 * np.pi, n_az, endpoint=False)
    r = np.arange(0.0, max_range, cell / 2)
    p = origin[None, None] + r[None, :, None] * np.stack([np.cos(az), np.sin(az)], -1)[:, None]   # [A, R, 2]
    ij = np.floor((p - lo) / cell).astype(np.int64)
    ok = (ij >= 0).all(-1) & (ij[..., 0] < occ.shape[0]) & (ij[..., 1] < occ.shape[1])
    ij = np.where(ok[..., None], ij, 0)
    hit = occ[ij[..., 0], ij[..., 1]] & ok
    before = np.cumsum(hit, axis=1) - hit == 0   # no wall strictly before this step
    free = np.zeros_like(occ)
    sel = before & ok
    free[ij[sel, 0], ij[sel, 1]] = True
    return free


def plane_points(z: float, drawn, poses, floor: float, ceiling: float,
                 cfg: LayoutConfig = LayoutConfig()) -> np.ndarray:
    """float32 [M, 3]: points of the horizontal plane at height ``z`` [m] that the ``poses`` (float [F, 4, 4]
    world_T_radar) could see past the walls drawn in ``drawn`` (float [N, 3]; its points between ``floor``
    and ``ceiling`` are the walls), on an x-y grid of ``cfg.spacing``; empty when nothing is seen."""
    drawn, poses = _as_points(drawn, "drawn points"), np.asarray(poses, np.float64).reshape(-1, 4, 4)
    poses = poses[:: max(1, cfg.pose_step)]
    band = (drawn[:, 2] > floor + cfg.wall_margin) & (drawn[:, 2] < ceiling - cfg.wall_margin)
    walls = drawn[band, :2]
    if len(poses) == 0 or len(walls) < 3:
        return np.zeros((0, 3), np.float32)
    pos = poses[:, :2, 3]
    lo, hi = pos.min(0) - cfg.max_range, pos.max(0) + cfg.max_range   # all a pose can see
    walls = walls[np.all((walls >= lo) & (walls < hi), 1)]
    if len(walls) < 3:
        return np.zeros((0, 3), np.float32)
    shape = np.ceil((hi - lo) / cfg.wall_cell).astype(int) + 1
    wij = np.floor((walls - lo) / cfg.wall_cell).astype(np.int64)
    counts = np.zeros(shape, np.int64)
    np.add.at(counts, (wij[:, 0], wij[:, 1]), 1)
    # relative to the cloud's own density: a fog of scattered points inside the room does not block
    occ = counts >= max(cfg.wall_min_points, np.percentile(counts[counts > 0], cfg.wall_percentile))
    # candidate plane points: the grid within max_range of the path and inside the walls' hull
    gx = np.arange(lo[0], hi[0], cfg.spacing)
    gy = np.arange(lo[1], hi[1], cfg.spacing)
    xy = np.stack(np.meshgrid(gx, gy, indexing="ij"), -1).reshape(-1, 2)
    xy = xy[cKDTree(pos).query(xy, distance_upper_bound=cfg.max_range)[0] <= cfg.max_range]
    if cfg.hull:
        xy = xy[_hull_mask(walls, xy)]
    if len(xy) == 0:
        return np.zeros((0, 3), np.float32)
    pts = np.column_stack([xy, np.full(len(xy), z)]).astype(np.float32)
    cij = np.floor((xy - lo) / cfg.wall_cell).astype(np.int64)
    seen = np.zeros(len(pts), bool)
    for T in poses:
        todo = np.flatnonzero(~seen)
        if len(todo) == 0:
            break
        cand = todo[in_field_of_view(pts[todo], T, FIELD_OF_VIEW_DEG, cfg.max_range)]
        if len(cand) == 0:
            continue
        free = _free_space(occ, lo, cfg.wall_cell, T[:2, 3], cfg.max_range)
        seen[cand[free[cij[cand, 0], cij[cand, 1]]]] = True
    return pts[seen]


def add_layout(dense, coarse, poses, floor_height: float | None = None,
               cfg: LayoutConfig = LayoutConfig()) -> tuple[np.ndarray, dict]:
    """``(xyz float32 [N + M, 3], info)``: the reconstructed cloud ``dense`` (float [N, 3]) with the floor and
    ceiling points the ``poses`` (float [F, 4, 4] world_T_radar) could see appended.

    ``coarse`` (float [C, 3], the imaging's cloud) joins ``dense`` as evidence of walls and heights;
    ``floor_height`` [m]: a known floor z instead of the estimate. ``info``: ``floor_z``, ``ceiling_z`` [m],
    the cues that set them, ``floor_points``, ``ceiling_points``. Input with no drawn points or no poses is
    a no-op (``info["skipped"]`` says why).
    """
    dense = _as_points(dense, "dense cloud").astype(np.float32)
    drawn = np.concatenate([dense, _as_points(coarse, "coarse cloud").astype(np.float32)])
    poses = np.asarray(poses, np.float64).reshape(-1, 4, 4)
    if len(drawn) == 0 or len(poses) == 0:
        return dense, {"skipped": "no drawn points" if len(drawn) == 0 else "no poses", "floor_points": 0,
                       "ceiling_points": 0}
    floor, ceiling, info = estimate_heights(drawn, poses[:, :3, 3], cfg, floor_height)
    parts = [dense]
    info.update(floor_z=round(floor, 3), ceiling_z=round(ceiling, 3), floor_points=0, ceiling_points=0)
    for name, z, on in (("floor", floor, cfg.floor), ("ceiling", ceiling, cfg.ceiling)):
        if on:
            p = plane_points(z, dense if len(dense) >= 3 else drawn, poses, floor, ceiling, cfg)
            parts.append(p)
            info[f"{name}_points"] = len(p)
    return np.concatenate(parts), info

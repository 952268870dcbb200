"""Whole-scan reconstruction: imaging -> overlapping patches -> network -> one fused dense cloud.

Patches of ``poses`` frames start every ``poses // 2`` frames (half overlap), so every part of the scan is
seen by two patches. Each patch's dense output (patch frame) is moved back to the world frame, and the
union is fused: points are averaged within ``fuse_voxel`` cubes, and with ``min_support`` > 1 a fused point
survives only if its neighbourhood (``support_radius``) holds points from at least ``min_support`` patches
wherever the patches overlap (a detail that one patch hallucinates and its neighbour does not confirm is
dropped). The default is 1 (no confirmation): the local decoder's points grow from echoes, and two patches
see an echo in different frames, so confirmation cost far more recall than it saved precision (held-out
scan A:90002, weights 0.3.0 candidates: F@0.2 0.51 with 1, 0.39 with 2; precision 0.72 against 0.76).

Then the coarse points the network was given that lie more than ``keep_coarse_beyond`` from every fused
point are added (support 0): where the network drew nothing, the radar's own detection is the best evidence
there is, and without it a region the score head rejects whole is simply missing (docs/network.md has the
held-out figures).

``cull`` (off by default; ``reconstruct --cull-occluded``, :func:`visible_from_path`): drop the points
that lie more than a margin behind the first surface the cloud itself draws in their direction, as seen from
every radar position tried: returns from behind a surface (multipath, or what the radar sees past an edge)
that the network kept because its input had them.

``even`` (off by default; ``reconstruct --even CELL``): a cloud of even density instead, for a consumer that
weighs every point alike (the earth mover's distance, a mesher): each patch's input thinned to one point per
2·CELL cube before the network and the output to one per CELL cube (:func:`reconstruct_even`). It costs F-score:
the model card has the measured trade-off.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from millipcd.imaging import ImagingConfig, image_capture
from millipcd.patches import PatchConfig, make_patches
from millipcd.pointcloud import PointCloud, voxel_first
from millipcd.radar import FIELD_OF_VIEW_DEG, in_field_of_view, spherical


@dataclass(frozen=True)
class FuseConfig:
    fuse_voxel: float = 0.03       # [m]
    support_radius: float = 0.10   # [m]
    min_support: int = 1
    keep_coarse_beyond: float | None = 0.5   # [m]; None: the network's points only


@dataclass(frozen=True)
class CullConfig:
    cell_deg: float = 2.0     # [deg] azimuth x elevation cells of each position's view
    margin: float = 0.3       # [m] a point this far behind its cell's first surface is hidden from that position
    min_points: int = 5       # a cell's first surface: the range of its min_points-th nearest point
    pose_step: int = 25       # every pose_step-th radar position is tried


def visible_from_path(xyz, positions, cfg: CullConfig = CullConfig()) -> np.ndarray:
    """bool [N]: the points of ``xyz`` float [N, 3] [m] that at least one of ``positions`` float [F, 3] [m]
    (every ``cfg.pose_step``-th) sees, i.e. that lie at most ``cfg.margin`` behind the first surface of their
    direction cell (``cfg.cell_deg`` in azimuth and elevation around that position; the first surface is the
    range of the cell's ``cfg.min_points``-th nearest point, none in a cell with fewer)."""
    xyz = np.asarray(xyz, np.float64).reshape(-1, 3)
    positions = np.asarray(positions, np.float64).reshape(-1, 3)[:: max(1, cfg.pose_step)]
    keep = np.zeros(len(xyz), bool)
    for p in positions:
        r, az, el = spherical(xyz - p)
        key = np.floor(az / cfg.cell_deg).astype(np.int64) * 1_000_003 + np.floor(el / cfg.cell_deg).astype(np.int64)
        order = np.lexsort((r, key))                           # by cell, then by range
        ks, rs = key[order], r[order]
        start = np.r_[0, np.flatnonzero(np.diff(ks)) + 1]
        count = np.diff(np.r_[start, len(ks)])
        kth = rs[np.minimum(start + cfg.min_points - 1, start + count - 1)]
        first = np.where(count >= cfg.min_points, kth, np.inf)
        keep[order[rs <= np.repeat(first, count) + cfg.margin]] = True
    return keep


def fuse_patches(points: list[np.ndarray], views: list[np.ndarray] | None = None, cfg: FuseConfig = FuseConfig(),
                 fov=FIELD_OF_VIEW_DEG, max_range: float = 10.0) -> PointCloud:
    """Fuse per-patch world-frame clouds (each float [N_i, 3]) into one PointCloud.

    ``views[i]``: float [F_i, 4, 4] poses of patch i (a few are enough): a fused point counts as covered by
    patch i when one of those poses has it in its field of view. Without views, a patch covers its own
    bounding box. Attribute ``support``: patches with points within ``support_radius``.
    """
    kept = [i for i, p in enumerate(points) if len(p)]
    points = [np.asarray(points[i], np.float64).reshape(-1, 3) for i in kept]
    if not points:
        return PointCloud(np.zeros((0, 3), np.float32), {"support": np.zeros(0, np.int32)})
    xyz = np.concatenate(points)
    keys = np.floor(xyz / cfg.fuse_voxel).astype(np.int64)
    _, inv = np.unique(keys, axis=0, return_inverse=True)
    inv = inv.ravel()
    n = inv.max() + 1
    fused = np.zeros((n, 3))
    np.add.at(fused, inv, xyz)
    fused /= np.bincount(inv, minlength=n)[:, None]
    near = np.stack([cKDTree(p).query(fused, distance_upper_bound=cfg.support_radius)[0] < np.inf
                     for p in points], 1)
    if views is not None:
        views = [views[i] for i in kept]
        cover = np.stack([np.any([in_field_of_view(fused, T, fov, max_range) for T in v], axis=0) for v in views], 1)
    else:
        boxes = [(p.min(0) - cfg.support_radius, p.max(0) + cfg.support_radius) for p in points]
        cover = np.stack([np.all((fused >= lo) & (fused <= hi), 1) for lo, hi in boxes], 1)
    cover |= near
    support, covered = near.sum(1), cover.sum(1)
    keep = support >= np.minimum(cfg.min_support, covered)
    return PointCloud(fused[keep].astype(np.float32), {"support": support[keep].astype(np.int32)})


def reconstruct_even(model, points, intensity, cell: float) -> np.ndarray:
    """One patch's dense cloud at an even density: ``model.reconstruct`` of ``points`` float [N, 3] [m]
    (``intensity`` [N]) thinned to one point per ``2 * cell`` [m] cube, the output thinned to one per ``cell``
    cube. Where the radar passed close, the coarse cloud and so the network's children are dense; the ground
    truth is even, so a uniform resample of the plain output piles its mass up there."""
    idx = voxel_first(points, 2 * cell)
    dense = np.asarray(model.reconstruct(np.asarray(points)[idx], intensity=np.asarray(intensity)[idx]))
    return dense[voxel_first(dense, cell)] if len(dense) else dense


def keep_unexplained_coarse(fused: PointCloud, coarse: PointCloud, world_T_radar, beyond: float,
                            max_range: float | None = None) -> tuple[PointCloud, int]:
    """``fused`` plus the ``coarse`` points (world frame [m]; within ``max_range`` of a pose [F, 4, 4] when
    given, as the network's input was gated) farther than ``beyond`` [m] from every fused point, with support
    0; and how many were added."""
    from millipcd.metrics import gate_to_range

    xyz = coarse.xyz
    if max_range is not None:
        xyz = xyz[gate_to_range(xyz, np.asarray(world_T_radar)[:, :3, 3], max_range)]
    if len(fused):
        xyz = xyz[cKDTree(fused.xyz).query(xyz, distance_upper_bound=beyond)[0] > beyond]
    attrs = {k: np.concatenate([v, np.zeros(len(xyz), v.dtype)]) for k, v in fused.attributes.items()}
    return PointCloud(np.concatenate([fused.xyz, xyz.astype(np.float32)]), attrs), int(len(xyz))


def reconstruct_with_checkpoint(cap, checkpoint=None, *, poses: int | None = None,
                                keep_threshold: float | None = None, device: str = "cpu",
                                **kwargs) -> tuple[PointCloud, dict]:
    """:func:`reconstruct_capture` with a checkpoint (default: the shipped weights) at the patch settings it was
    trained with (``millipcd.weights.patch_settings``): its frames per patch unless ``poses`` is given, and its
    input range. ``cap``: a Capture, or a capture file's path (opened after the checkpoint is read, so that a
    bad checkpoint is the error a user sees first). ``keep_threshold``: every child's keep threshold (the local
    decoder's; ``reconstruct --keep-threshold``). Other keywords go to :func:`reconstruct_capture`. Returns
    (cloud, info with ``checkpoint``: its path)."""
    from pathlib import Path

    from millipcd.capture import Capture
    from millipcd.model import LocalConfig, load_checkpoint
    from millipcd.weights import default_checkpoint, patch_settings

    ckpt = Path(checkpoint) if checkpoint is not None else default_checkpoint()
    model, _ = load_checkpoint(ckpt, device=device)
    if keep_threshold is not None:
        if not isinstance(model.config, LocalConfig):
            raise ValueError(f"{ckpt}: a keep threshold is for the local decoder; this checkpoint has the "
                             f"{model.config.decoder} decoder")
        model.config.keep_threshold, model.config.far_keep_threshold = keep_threshold, None   # every child
    settings = patch_settings(ckpt)
    kwargs.update(poses=settings["poses"] if poses is None else poses, input_max_range=settings["input_max_range"])
    if isinstance(cap, (str, Path)):
        with Capture.open(cap) as opened:
            cloud, info = reconstruct_capture(opened, model, **kwargs)
    else:
        cloud, info = reconstruct_capture(cap, model, **kwargs)
    return cloud, {"checkpoint": str(ckpt), **info}


def reconstruct_capture(cap, model, poses: int = 750, imaging: ImagingConfig | None = None,
                        fuse: FuseConfig = FuseConfig(), seed: int = 0, batch_size: int = 8,
                        progress: bool = True, input_max_range: float | None = None,
                        coarse: PointCloud | None = None, layout: bool = False,
                        floor_height: float | None = None, even: float | None = None,
                        cull: CullConfig | None = None) -> tuple[PointCloud, dict]:
    """Dense world-frame cloud of a Capture with a MilliPCD-like ``model`` (``model.reconstruct``).

    ``input_max_range`` [m]: feed each patch only the coarse points within this distance of its poses, as
    the network was trained (``millipcd.weights.patch_settings`` of a checkpoint says). ``coarse``: the
    capture's frame-mode coarse cloud when the caller has imaged it already (else it is imaged here).
    ``layout``: (off by default here and in the CLI) add the room's floor (and, if configured, ceiling)
    planes (:func:`millipcd.layout.add_layout`) from the fused and coarse clouds and the poses; ``floor_height`` [m, world z]: a known floor (e.g. a phone's
    AR floor plane) instead of the estimated one.
    ``fuse.keep_coarse_beyond``: see :func:`keep_unexplained_coarse`. ``even`` [m]: an even density (module
    docstring), the fused cloud with the coarse points it kept thinned to one point per ``even`` cube too.
    ``cull``: drop the points hidden behind the cloud's own first surfaces (:func:`visible_from_path`).
    Returns (fused cloud, info dict: patches, coarse points, per-patch outputs before fusion, coarse points
    kept, and with the layout its ``layout`` dict: floor / ceiling heights and points added).
    """
    from tqdm.auto import tqdm

    if coarse is None:
        coarse = image_capture(cap, mode="frame", config=imaging, progress=progress)
    if len(coarse) == 0:
        raise ValueError(f"{cap.path}: imaging found no points; nothing to reconstruct")
    n_in = model.config.input_points
    cfg = PatchConfig(poses=min(poses, cap.num_frames), stride=max(1, min(poses, cap.num_frames) // 2),
                      input_points=n_in, min_input_points=16, input_max_range=input_max_range)
    skipped: list = []
    patches = list(make_patches(coarse, cap.world_T_radar, None, None, cfg, seed, skipped))
    if not patches:
        raise ValueError(f"{cap.path}: no patch has at least {cfg.min_input_points} coarse points")
    outputs = []
    for a in tqdm(range(0, len(patches), batch_size), desc="network", unit="batch", disable=not progress,
                  leave=False):
        batch = patches[a:a + batch_size]
        if even is not None:
            dense = [reconstruct_even(model, p.input, p.input_intensity, even) for _, p in batch]
        else:
            x = np.stack([p.input for _, p in batch])
            dense = model.reconstruct(x, intensity=np.stack([p.input_intensity for _, p in batch]))
        outputs += [d + p.origin for d, (_, p) in zip(dense, batch)]
    # a handful of poses per patch define what it could see (for the fusion's confirmation rule)
    views = [cap.world_T_radar[p.frames[0]:p.frames[1]][:: max(1, cfg.poses // 8)] for _, p in patches]
    fused = fuse_patches(outputs, views, fuse)
    info = {"patches": len(patches), "skipped_patches": len(skipped), "coarse_points": len(coarse),
            "patch_poses": cfg.poses, "dense_points_before_fusion": int(sum(len(o) for o in outputs))}
    if fuse.keep_coarse_beyond is not None:
        fused, info["coarse_points_kept"] = keep_unexplained_coarse(fused, coarse, cap.world_T_radar,
                                                                    fuse.keep_coarse_beyond, input_max_range)
    if cull is not None:
        seen = visible_from_path(fused.xyz, cap.world_T_radar[:, :3, 3], cull)
        info["culled_points"] = int((~seen).sum())
        fused = fused.select(seen)
    if even is not None:
        fused = fused.select(voxel_first(fused.xyz, even))
    info["dense_points"] = len(fused)
    if layout:
        from millipcd.layout import add_layout

        xyz, info["layout"] = add_layout(fused.xyz, coarse.xyz, cap.world_T_radar, floor_height=floor_height)
        added = len(xyz) - len(fused)
        attrs = {k: np.concatenate([v, np.zeros(added, v.dtype)]) for k, v in fused.attributes.items()}
        fused = PointCloud(xyz, attrs)   # layout points have support 0: no patch drew them
        info["dense_points"] = len(fused)
    return fused, info

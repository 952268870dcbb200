"""Patches of a capture: windows of consecutive frames, their coarse points and their visible ground truth.

A patch covers frames [a, b) (``poses`` frames; 750 = 15 s at 50 fps, the paper's default). Its input is the
coarse cloud of those frames (the capture is imaged once, in the paper's per-frame mode, and split by the
``frame`` attribute of each point); its ground truth is the capture's ground-truth points that the patch's
poses could see (field of view, within ``max_range``, unoccluded), given by a caller-supplied ``visible`` function (ray casting against the room mesh for
simulated rooms, field of view and range for a phone's point cloud). Both are expressed in the patch
frame: the world frame translated to the mean radar position of the patch (axes stay the world's, z up).

Sampling rule (seeded by ``numpy.random.default_rng([seed, patch_index])``): a cloud with at least n points
gives a uniform random subset of n without replacement; a cloud with m < n points (but at least
``min_input_points``) gives all m points plus n - m drawn again with replacement; a patch with fewer than
``min_input_points`` coarse points, or no visible ground truth, is skipped and reported.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Iterator

import numpy as np

from millipcd.metrics import gate_to_range
from millipcd.options import NO_OPTION, option
from millipcd.pointcloud import PointCloud


@dataclass(frozen=True)
class PatchConfig:
    """How a capture is cut into patches. A field's metadata (``millipcd.options``) makes its option of
    ``millipcd dataset build``, ``derive`` and ``from-captures``, or says it has none."""

    poses: int = field(default=750, metadata=option("frames per patch (paper: 250/500/750)", lo=1))
    stride: int | None = field(default=None, metadata=option(
        "frames between patch starts", lo=1, default_help="--poses, no overlap"))
    input_points: int = field(default=1024, metadata=option("coarse points per patch", lo=1))
    output_points: int = field(default=2048, metadata=option("ground-truth points per patch", lo=1))
    min_input_points: int = field(default=64, metadata=option("skip a patch with fewer coarse points", lo=1))
    # half-angles [deg] for the visible ground truth
    fov: tuple[float, float] = field(default=(60.0, 30.0), metadata=NO_OPTION)
    # Ground truth within 5 m of a pose [m]: on simulated scans 75 % of the coarse points lie within 2.2 m and
    # 87 % within 6 m of the radar, so surfaces further away are ones the radar barely sees; with 10 m the
    # small network trained on 70 patches only learned a blob around the input.
    max_range: float = field(default=5.0, metadata=option(
        "ground truth only within this distance of a patch pose [m]", flag="--gt-max-range", lo=0, lo_open=True))
    # Coarse points only within this distance of a pose of the patch [m] (None: all). The network then spends
    # its input on the part of the room its ground truth covers; the Traditional baseline is gated the same
    # way when it is scored.
    input_max_range: float | None = field(default=None, metadata=option(
        "coarse points only within this distance of a patch pose [m]", lo=0, lo_open=True, default_help="all"))

    def __post_init__(self):
        if self.poses < 1 or (self.stride is not None and self.stride < 1):
            raise ValueError("PatchConfig: poses and stride must be >= 1")
        if self.input_max_range is not None and not self.input_max_range > 0:
            raise ValueError(f"PatchConfig: input_max_range must be > 0 m or None, got {self.input_max_range}")


@dataclass
class Patch:
    """One training sample. input float32 [N_in, 3], gt float32 [N_out, 3] (patch frame, m),
    input_intensity float32 [N_in], origin float64 [3] (world), frames (a, b), positions float32 [b - a, 3]
    (the radar positions of the patch's frames, patch frame, m)."""

    input: np.ndarray
    input_intensity: np.ndarray
    gt: np.ndarray
    origin: np.ndarray
    frames: tuple[int, int]
    coarse_points: int        # coarse points in the window before sampling
    visible_points: int       # visible ground-truth points before sampling
    positions: np.ndarray | None = None


def patch_windows(num_frames: int, poses: int, stride: int | None = None) -> list[tuple[int, int]]:
    """Frame windows [a, b) of length ``poses`` every ``stride`` frames, plus one ending at the last frame
    when the stride does not reach it (so no frame is left out); a capture shorter than one patch gives one
    window over all its frames."""
    stride = stride or poses
    if num_frames <= 0:
        return []
    if num_frames <= poses:
        return [(0, num_frames)]
    windows = [(a, a + poses) for a in range(0, num_frames - poses + 1, stride)]
    if windows[-1][1] < num_frames:
        windows.append((num_frames - poses, num_frames))
    return windows


def sample_indices(m: int, n: int, rng: np.random.Generator) -> np.ndarray:
    """int [n] indices into m points by the module's sampling rule (m > 0)."""
    if m >= n:
        return np.sort(rng.choice(m, n, replace=False))
    return np.concatenate([np.arange(m), rng.choice(m, n - m, replace=True)])


def split_by_frame(cloud: PointCloud, windows) -> list[np.ndarray]:
    """For each window [a, b), the indices of the cloud's points whose ``frame`` attribute lies in it."""
    order = np.argsort(cloud.frame, kind="stable")
    frames = cloud.frame[order]
    return [order[np.searchsorted(frames, a):np.searchsorted(frames, b)] for a, b in windows]


def make_patches(coarse: PointCloud, poses: np.ndarray, ground_truth: np.ndarray | None,
                 visible: Callable[[np.ndarray], np.ndarray] | None, config: PatchConfig = PatchConfig(),
                 seed: int = 0, skipped: list | None = None) -> Iterator[tuple[int, Patch]]:
    """Yield (patch index, Patch) for every window of the capture.

    Args:
        coarse: the capture's coarse cloud in the world frame, with a ``frame`` attribute (frame mode).
        poses: float64 [frame, 4, 4] world_T_radar.
        ground_truth: float32 [M, 3] world points, or None (then ``gt`` is empty: inference only).
        visible: poses [F, 4, 4] -> bool [M] over ``ground_truth``.
        skipped: if given, (index, frames, reason) of each skipped window is appended to it.
    """
    windows = patch_windows(len(poses), config.poses, config.stride)
    for k, ((a, b), idx) in enumerate(zip(windows, split_by_frame(coarse, windows))):
        rng = np.random.default_rng([seed, k])
        if config.input_max_range is not None:
            idx = idx[gate_to_range(coarse.xyz[idx], poses[a:b, :3, 3], config.input_max_range)]
        if len(idx) < config.min_input_points:
            if skipped is not None:
                skipped.append((k, (a, b), f"{len(idx)} coarse points < {config.min_input_points}"))
            continue
        origin = poses[a:b, :3, 3].mean(axis=0)
        pick = idx[sample_indices(len(idx), config.input_points, rng)]
        gt = np.zeros((0, 3), np.float32)
        n_visible = 0
        if ground_truth is not None:
            mask = visible(poses[a:b]) if visible is not None else np.ones(len(ground_truth), bool)
            vis = ground_truth[mask]
            n_visible = len(vis)
            if n_visible == 0:
                if skipped is not None:
                    skipped.append((k, (a, b), "no visible ground truth"))
                continue
            gt = (vis[sample_indices(len(vis), config.output_points, rng)] - origin).astype(np.float32)
        yield k, Patch(input=(coarse.xyz[pick] - origin).astype(np.float32),
                       input_intensity=coarse.intensity[pick].astype(np.float32), gt=gt,
                       origin=origin.astype(np.float64), frames=(a, b), coarse_points=int(len(idx)),
                       visible_points=int(n_visible),
                       positions=(poses[a:b, :3, 3] - origin).astype(np.float32))

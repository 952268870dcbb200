"""Capture -> coarse point cloud in the world frame (the paper's Reflection Points Generator).

Two modes:
- "frame" (the paper's, default): each frame is backprojected and thresholded on its own; its local
  points are moved to the world frame with that frame's ``world_T_radar`` and all frames are merged.
- "world": each frame's SNR image (coherent within the frame) is accumulated non-coherently into one
  world-frame voxel grid; a world voxel becomes a point when the frames that observed it agree. A
  point that a single pose sees (multipath ghosts, noise) is suppressed.
"""

from __future__ import annotations

import time

import numpy as np
import torch
from tqdm.auto import tqdm

from millipcd.imaging.backprojection import Backprojector
from millipcd.imaging.grid import ImagingConfig
from millipcd.pointcloud import PointCloud


def _frame_range(num_frames: int, frames) -> range:
    if frames is None:
        return range(num_frames)
    if isinstance(frames, str):
        a, _, b = frames.partition(":")
        try:
            frames = slice(int(a) if a.strip() else None, int(b) if b.strip() else None)
        except ValueError:
            raise ValueError(f"frames {frames!r}: expected A:B with integers (Python slice)") from None
    if isinstance(frames, slice):
        return range(*frames.indices(num_frames))
    raise TypeError("frames must be None, a slice or 'A:B'")


def image_frames(adc_source, poses, radar, config: ImagingConfig | None = None, mode: str = "frame",
                 frame_indices=None, device="cpu", progress: bool = True,
                 backprojector: Backprojector | None = None, log=None) -> PointCloud:
    """Image frames given as an indexable ``adc_source`` (``adc_source[a:b]`` -> complex64 [F, L, T, R, N]).

    Args:
        poses: float64 [frame, 4, 4] world_T_radar of every frame of the source.
        frame_indices: range of frames to image (default: all).
        log: called with one line naming the frames left out because their ADC samples are not finite
            (NaN or inf; a frame with one such sample would image as NaN and detect nothing); default:
            ``warnings.warn``.
    Returns:
        PointCloud in the world frame with attributes intensity float32, snr_db float32 and frame int32
        (frame mode) or hits int32 (world mode).
    """
    if mode not in ("frame", "world"):
        raise ValueError(f"mode must be 'frame' or 'world' (got {mode!r})")
    bp = backprojector or Backprojector(radar, config, device=device)
    cfg = bp.config
    idx = frame_indices if frame_indices is not None else range(len(poses))
    if len(idx) == 0:
        raise ValueError("no frames to image")
    pts_local = torch.as_tensor(bp.grid.points().reshape(-1, 3), dtype=torch.float32, device=bp.device)
    acc = _WorldAccumulator(cfg) if mode == "world" else None
    clouds = []
    bar = tqdm(total=len(idx), unit="frame", desc=f"imaging ({mode})", disable=not progress, leave=False)
    start = idx[0]
    bad = []   # frames whose ADC samples are not all finite: imaged as nothing, named at the end
    while start < idx[-1] + 1:
        stop = min(start + cfg.chunk_frames, idx[-1] + 1)
        adc = adc_source[start:stop]
        T = torch.as_tensor(np.asarray(poses[start:stop]), dtype=torch.float32, device=bp.device)
        finite = np.isfinite(np.asarray(adc)).reshape(len(adc), -1).all(axis=1)
        if not finite.all():
            bad += (np.flatnonzero(~finite) + start).tolist()
            adc = np.where(finite.reshape((-1,) + (1,) * (np.ndim(adc) - 1)), adc, 0)
        if mode == "frame":
            mag, snr, keep = bp.image_detect(adc)
        else:   # every voxel's SNR is summed: the float64 image
            mag, snr = bp.image(adc, exact=True)
            keep = bp.detect(mag, snr)
        keep[torch.as_tensor(~finite, device=keep.device)] = False
        f, voxel = torch.nonzero(keep.reshape(keep.shape[0], -1), as_tuple=True)
        if mode == "frame":
            p = pts_local[voxel]
            world = torch.einsum("nij,nj->ni", T[f, :3, :3], p) + T[f, :3, 3]
            m = mag.reshape(mag.shape[0], -1)[f, voxel]
            s = snr.reshape(snr.shape[0], -1)[f, voxel]
            clouds.append(PointCloud(world.cpu().numpy(), {
                "intensity": m.cpu().numpy().astype(np.float32),
                "snr_db": (20 * torch.log10(s)).cpu().numpy().astype(np.float32),
                "frame": (f + start).cpu().numpy().astype(np.int32)}))
        elif finite.any():
            ok = torch.as_tensor(finite, device=bp.device)   # a left-out frame adds no observations
            acc.add(T[ok], pts_local, snr.reshape(snr.shape[0], -1)[ok], keep.reshape(keep.shape[0], -1)[ok])
        bar.update(stop - start)
        start = stop
    bar.close()
    if bad:
        shown = ", ".join(map(str, bad[:10])) + (", ..." if len(bad) > 10 else "")
        msg = (f"{len(bad)} of {len(idx)} frames left out: their ADC samples contain NaN or inf "
               f"(frame{'s' if len(bad) > 1 else ''} {shown})")
        if log is None:
            import warnings
            warnings.warn(msg, stacklevel=2)
        else:
            log(msg)
    return PointCloud.concatenate(clouds) if mode == "frame" else acc.points()


class _WorldAccumulator:
    """Sparse world-voxel sums of per-frame SNR (non-coherent across frames)."""

    def __init__(self, cfg: ImagingConfig):
        self.cfg = cfg
        self.keys = torch.zeros(0, dtype=torch.int64)
        self.sums = torch.zeros(0, 6, dtype=torch.float64)   # n_obs, sum snr, hits, sum snr*xyz

    @staticmethod
    def _key(ijk):
        off = 1 << 20
        return ((ijk[:, 0] + off) << 42) | ((ijk[:, 1] + off) << 21) | (ijk[:, 2] + off)

    def add(self, T, pts_local, snr, keep):
        world = torch.einsum("fij,pj->fpi", T[:, :3, :3], pts_local) + T[:, None, :3, 3]   # [F, P, 3]
        world = world.reshape(-1, 3)
        s = snr.reshape(-1).double()
        hit = keep.reshape(-1).double()
        ijk = torch.floor(world / self.cfg.world_voxel).to(torch.int64)
        vals = torch.cat([torch.ones_like(s)[:, None], s[:, None], hit[:, None], s[:, None] * world.double()], 1)
        keys = torch.cat([self.keys, self._key(ijk).cpu()])
        vals = torch.cat([self.sums, vals.cpu()])
        uniq, inv = torch.unique(keys, return_inverse=True)
        sums = torch.zeros(len(uniq), 6, dtype=torch.float64).index_add_(0, inv, vals)
        self.keys, self.sums = uniq, sums

    def points(self) -> PointCloud:
        n, s, hits = self.sums[:, 0], self.sums[:, 1], self.sums[:, 2]
        mean_snr = s / n
        keep = (mean_snr >= 10 ** (self.cfg.world_snr_db / 20)) & (hits >= self.cfg.world_min_hits)
        xyz = self.sums[keep, 3:] / s[keep, None]
        return PointCloud(xyz.numpy().astype(np.float32), {
            "intensity": mean_snr[keep].numpy().astype(np.float32),
            "snr_db": (20 * torch.log10(mean_snr[keep])).numpy().astype(np.float32),
            "hits": hits[keep].numpy().astype(np.int32)})


def image_capture(cap, mode: str = "frame", frames=None, config: ImagingConfig | None = None,
                  device="cpu", progress: bool = True, log=None) -> PointCloud:
    """Coarse point cloud of a Capture (or a capture path) in the world frame.

    ``frames``: None (all), a slice, or "A:B". See ``image_frames`` for the returned attributes.
    """
    from millipcd.capture import Capture

    own = not isinstance(cap, Capture)
    cap = Capture.open(cap) if own else cap
    try:
        if cap.num_frames == 0:
            raise ValueError(f"{cap.path}: capture has no frames")
        idx = _frame_range(cap.num_frames, frames)
        if len(idx) == 0:
            raise ValueError(f"{cap.path}: frame range {frames} selects no frames of {cap.num_frames}")
        return image_frames(cap.adc, cap.world_T_radar, cap.radar, config, mode, idx, device, progress,
                            log=None if log is None else (lambda m: log(f"{cap.path}: {m}")))
    finally:
        if own:
            cap.close()


def timed_image_capture(*args, **kw):
    """``image_capture`` and the seconds it took."""
    t0 = time.perf_counter()
    cloud = image_capture(*args, **kw)
    return cloud, time.perf_counter() - t0

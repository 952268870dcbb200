"""Backprojection along a trajectory: one coherent image from the channels of many frames (a synthetic aperture).

Per-frame imaging (``millipcd.imaging.pipeline``) sums the virtual channels of one frame and merges the
frames' detections. Here every channel of every frame is one element of a single array: for voxel p and
channel (frame f, TX slot i, RX j), with tx and rx the antenna positions moved by the frame's
``world_T_radar``, Algorithm 1 of :mod:`millipcd.imaging.bpcore` (the core ``Backprojector`` uses too)
samples the channel's range profile at d = (|p - tx| + |p - rx|) / 2, multiplies it by
w(d) a_v exp(-j 4 pi d / lambda) and sums over all channels. It needs poses accurate to a fraction of a
wavelength (4.8 mm), so it is for a rail or a grid, not a handheld phone track.

The operator is too large to keep (voxels x channels x 2), so its rows are made (float64) and applied
(float32) one chunk of voxels at a time; detection decides in float64 (``bpcore.detect_exact``), so the
points are those of the float64 image (``image_aperture(..., exact=True)``).

The image lives on a polar grid (``PolarGrid``) in a reference frame ``ref_T_world`` (default the world
frame; ``hw import-grid`` makes the world the radar frame at the centre of the grid). Detection follows
``ImagingConfig``'s rules (SNR against the backprojected noise floor, dynamic range to the image's peak,
3x3x3 local maximum), applied once to the one image.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from millipcd.imaging import bpcore
from millipcd.imaging.grid import ImagingConfig, PolarGrid
from millipcd.pointcloud import PointCloud
from millipcd.radar import RadarConfig
from millipcd.rangefft import range_axis


@dataclass
class ApertureImage:
    """A coherent image over all channels of a trajectory.

    Attributes:
        grid: the PolarGrid (ranges [Nr] m, azimuths [Na] rad, elevations [Ne] rad) in the reference frame.
        magnitude: float32 [Nr, Na, Ne] |image| (arbitrary units).
        snr: float32 [Nr, Na, Ne] magnitude over the backprojected noise floor (amplitude ratio).
        channels: channels summed (frames x TX x RX).
    """

    grid: PolarGrid
    magnitude: np.ndarray
    snr: np.ndarray
    channels: int
    # float64 decisions for a float32 image: (sigma [1], level [1], RowBounds, exact_at); None: decide on the arrays
    float64_decisions: tuple | None = field(default=None, repr=False)

    def _detect(self, config: ImagingConfig | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(magnitude, snr, point mask) [Nr, Na, Ne]: the float64 values at the points where they were computed."""
        cfg = config or ImagingConfig()
        mag = torch.tensor(self.magnitude).reshape(1, -1)
        snr = torch.tensor(self.snr).reshape(1, -1)
        if self.float64_decisions is None:
            keep = bpcore.detect(mag.reshape((1,) + self.grid.shape), snr.reshape((1,) + self.grid.shape), cfg)
        else:
            keep = bpcore.detect_exact(mag, snr, *self.float64_decisions[:3], cfg, self.float64_decisions[3])
        return tuple(x.reshape(self.grid.shape).numpy() for x in (mag, snr, keep))

    def detect(self, config: ImagingConfig | None = None) -> np.ndarray:
        """bool [Nr, Na, Ne]: voxels that pass the three rules of ``ImagingConfig`` (decided in float64)."""
        return self._detect(config)[2]

    def points(self, config: ImagingConfig | None = None) -> PointCloud:
        """Detected voxels as a PointCloud in the reference frame (attributes intensity, snr_db: float64's,
        rounded to float32)."""
        mag, snr, keep = self._detect(config)
        xyz = self.grid.points()[keep]
        return PointCloud(xyz.astype(np.float32), {
            "intensity": mag[keep].astype(np.float32),
            "snr_db": (20 * np.log10(np.maximum(snr[keep], 1e-30))).astype(np.float32)})


def channel_positions(radar: RadarConfig, world_T_radar, ref_T_world=None) -> tuple[np.ndarray, np.ndarray]:
    """(tx float64 [F, T, 3], rx float64 [F, R, 3]): the antennas of every frame in the reference frame [m]."""
    T = np.asarray(world_T_radar, dtype=np.float64).reshape(-1, 4, 4)
    if ref_T_world is not None:
        T = np.asarray(ref_T_world, dtype=np.float64) @ T
    tx = radar.tx_positions[list(radar.tx_order)]
    rx = radar.rx_positions
    move = lambda p: np.einsum("fij,kj->fki", T[:, :3, :3], p) + T[:, None, :3, 3]  # noqa: E731
    return move(tx), move(rx)


def aperture_taper(tx: np.ndarray, rx: np.ndarray, kind: str = "hann") -> np.ndarray:
    """float64 [F*T*R] weights summing to 1: ``bpcore.hann_taper`` over the channels' phase centres (tx+rx)/2,
    separable in y and in z (the aperture's sidelobes from -13 dB to about -31 dB)."""
    return bpcore.hann_taper(((tx[:, :, None, :] + rx[:, None, :, :]) / 2).reshape(-1, 3), kind)


def image_aperture(adc, world_T_radar, radar: RadarConfig, config: ImagingConfig | None = None,
                   grid: PolarGrid | None = None, ref_T_world=None, taper: str | None = None, device="cpu",
                   voxel_chunk: int = 2048, exact: bool = False) -> ApertureImage:
    """One coherent image from all frames of ``adc``.

    Args:
        adc: complex64 [F, loop, tx, rx, sample] (anything ``np.asarray`` turns into that, e.g. ``cap.adc``).
        world_T_radar: float64 [F, 4, 4] pose of each frame [m].
        config: range window, padding, loop handling and amplitude weight (``ImagingConfig``); its grid
            fields define the grid unless ``grid`` is given.
        ref_T_world: float64 [4, 4] the image's frame (default: the world frame).
        taper: "hann" (separable over the aperture's y and z extent) or "none"; default ``config.array_taper``.
        exact: sum in float64 (the reference the float32 image's float64 decisions equal).
    """
    cfg = config or ImagingConfig()
    grid = grid or PolarGrid.from_config(radar, cfg)
    dev = torch.device(device)
    prof = bpcore.range_profiles(adc, cfg, dev)                                # [F, T, R, M] complex128
    f_, t_, r_, m = prof.shape
    flat = prof.reshape(1, -1)                                                 # [1, V*M], V = F*T*R
    sigma, level = bpcore.noise_floor(flat)
    tx, rx = channel_positions(radar, world_T_radar, ref_T_world)
    if tx.shape[0] != f_:
        raise ValueError(f"{tx.shape[0]} poses for {f_} frames")
    wts = aperture_taper(tx, rx, cfg.array_taper if taper is None else taper)  # [V]
    bin_width = float(range_axis(radar, cfg.pad)[1])
    rho = bpcore.bin_correlation(cfg.window, radar.num_samples, cfg.pad)
    base = np.arange(f_ * t_ * r_) * m                                         # [V]
    pts = grid.points().reshape(-1, 3)
    x32 = flat[0].to(torch.complex64)

    def rows(p):
        """The rows of voxels p [P, 3]: (flat bin indices [P, V, 2], weights complex128 [P, V, 2], norm [P])."""
        i0, frac, corr = bpcore.channel_terms(bpcore.distances(p, tx, rx), bin_width, m, radar.wavelength,
                                              cfg.amplitude, wts)
        idx = (base[None] + i0)[..., None] + np.arange(2)
        return idx, bpcore.interpolation(corr, frac), bpcore.noise_norm(corr, frac, rho)

    mag = torch.empty(len(pts), dtype=torch.float64 if exact else torch.float32)
    norm = np.empty(len(pts))
    l1 = np.empty(len(pts))
    for a in range(0, len(pts), voxel_chunk):
        idx, vals, norm[a:a + voxel_chunk] = rows(pts[a:a + voxel_chunk])
        l1[a:a + voxel_chunk] = np.abs(vals).reshape(len(vals), -1).sum(1)
        idx = torch.as_tensor(idx, device=dev)
        if exact:
            s = _dot(torch.as_tensor(vals, device=dev), flat[0][idx])
        else:
            s = _dot(torch.as_tensor(vals, dtype=torch.complex64, device=dev), x32[idx])
        mag[a:a + voxel_chunk] = s.abs().cpu()
    norm32 = torch.as_tensor(norm, dtype=torch.float32)
    snr = bpcore.snr_of(mag[None], sigma.cpu(), norm32)[0]
    channels = int(f_ * t_ * r_)
    if exact:
        return ApertureImage(grid, mag.float().reshape(grid.shape).numpy(), snr.float().reshape(grid.shape).numpy(),
                             channels)

    def exact_at(fi, vox):
        """float64 (mag, snr), rounded to float32 [K], of voxels ``vox`` [K] (of the one image: fi is 0)."""
        s = torch.empty(len(vox), dtype=torch.complex128)
        for a in range(0, len(vox), voxel_chunk):
            idx, vals, _ = rows(pts[vox[a:a + voxel_chunk].numpy()])
            idx = torch.as_tensor(idx, device=dev)
            s[a:a + voxel_chunk] = _dot(torch.as_tensor(vals, device=dev), flat[0][idx]).cpu()
        return s.abs().float(), (s.abs() / (sigma.cpu()[0] * norm32[vox].double() + 1e-30)).float()

    bounds = bpcore.RowBounds.of(grid.shape, norm32, torch.as_tensor(l1), terms=2 * channels)
    return ApertureImage(grid, mag.reshape(grid.shape).numpy(), snr.reshape(grid.shape).numpy(), channels,
                         float64_decisions=(sigma.cpu(), level.cpu(), bounds, exact_at))


def _dot(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """[P]: sum_k a_k b_k of each row of a, b [P, V, 2] (a batched product: 3x faster than a reduction)."""
    return (a.reshape(len(a), 1, -1) @ b.reshape(len(b), -1, 1)).reshape(len(a))


def sharpness(image: np.ndarray) -> float:
    """Image sharpness sum |I|^4 / (sum |I|^2)^2 (the standard autofocus measure; larger = more focused)."""
    p = np.asarray(image, dtype=np.float64) ** 2
    return float((p ** 2).sum() / p.sum() ** 2)

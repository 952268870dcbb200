"""Backprojection along a trajectory: one coherent image from the channels of many frames (a synthetic aperture).

Per-frame imaging (``millipcd.imaging.pipeline``) sums the virtual channels of one frame and merges the
frames' detections. Here every channel of every frame is one element of a single array: for voxel p and
channel (frame f, TX slot i, RX j), with tx and rx the antenna positions moved by the frame's
``world_T_radar``, the (loop-averaged, phase-centred, zero-padded) range profile is sampled at
d = (|p - tx| + |p - rx|) / 2, multiplied by w(d) exp(-j 4 pi d / lambda) and summed over all channels.
That is Algorithm 1 with the aperture of the whole scan; it needs poses accurate to a fraction of a
wavelength (4.8 mm), so it is for a rail or a grid, not a handheld phone track.

The image lives on a polar grid (``PolarGrid``) in a reference frame ``ref_T_world`` (default the world
frame; ``hw import-grid`` makes the world the radar frame at the centre of the grid). Detection follows
``ImagingConfig``'s rules (SNR against the backprojected noise floor, dynamic range to the image's peak,
3x3x3 local maximum), applied once to the one image.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from millipcd.imaging.grid import ImagingConfig, PolarGrid
from millipcd.imaging.range import torch_range_spectrum
from millipcd.pointcloud import PointCloud
from millipcd.radar import RadarConfig
from millipcd.rangefft import make_window, range_axis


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

    def detect(self, config: ImagingConfig | None = None) -> np.ndarray:
        """bool [Nr, Na, Ne]: voxels that pass the three rules of ``ImagingConfig``."""
        cfg = config or ImagingConfig()
        mag = torch.as_tensor(self.magnitude)
        keep = torch.as_tensor(self.snr) >= 10 ** (cfg.snr_db / 20)
        keep &= mag >= mag.max() * 10 ** (-cfg.dynamic_range_db / 20)
        if cfg.peaks:
            pooled = torch.nn.functional.max_pool3d(mag[None, None], 3, stride=1, padding=1)[0, 0]
            keep &= mag >= pooled
        return keep.numpy()

    def points(self, config: ImagingConfig | None = None) -> PointCloud:
        """Detected voxels as a PointCloud in the reference frame (attributes intensity, snr_db)."""
        keep = self.detect(config)
        xyz = self.grid.points()[keep]
        return PointCloud(xyz.astype(np.float32), {
            "intensity": self.magnitude[keep].astype(np.float32),
            "snr_db": (20 * np.log10(np.maximum(self.snr[keep], 1e-30))).astype(np.float32)})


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
    """float64 [F*T*R] weights summing to 1: a separable Hann taper over the extent of the channels'
    phase centres (tx+rx)/2 in y and in z (the aperture's sidelobes from -13 dB to about -30 dB)."""
    c = ((tx[:, :, None, :] + rx[:, None, :, :]) / 2).reshape(-1, 3)
    w = np.ones(len(c))
    if kind == "hann":
        for k in (1, 2):
            u = np.unique(np.round(c[:, k], 6))
            if len(u) < 3:
                continue
            lo, hi = c[:, k].min(), c[:, k].max()
            step = np.min(np.diff(u))
            w *= 0.5 - 0.5 * np.cos(2 * np.pi * (c[:, k] - lo + step) / (hi - lo + 2 * step))
    elif kind != "none":
        raise ValueError(f"aperture taper must be hann or none (got {kind!r})")
    return w / w.sum()


def image_aperture(adc, world_T_radar, radar: RadarConfig, config: ImagingConfig | None = None,
                   grid: PolarGrid | None = None, ref_T_world=None, taper: str = "hann", device="cpu",
                   voxel_chunk: int = 4096) -> ApertureImage:
    """One coherent image from all frames of ``adc``.

    Args:
        adc: complex64 [F, loop, tx, rx, sample] (anything ``np.asarray`` turns into that, e.g. ``cap.adc``).
        world_T_radar: float64 [F, 4, 4] pose of each frame [m].
        config: range window, padding, loop handling and amplitude weight (``ImagingConfig``); its grid
            fields define the grid unless ``grid`` is given.
        ref_T_world: float64 [4, 4] the image's frame (default: the world frame).
        taper: "hann" (separable over the aperture's y and z extent) or "none".
    """
    cfg = config or ImagingConfig()
    grid = grid or PolarGrid.from_config(radar, cfg)
    dev = torch.device(device)
    x = torch.as_tensor(np.asarray(adc)).to(dev, torch.complex64)
    if x.ndim != 5:
        raise ValueError(f"adc must be [frame, loop, tx, rx, sample], got shape {tuple(x.shape)}")
    x = x.mean(dim=1) if cfg.loops == "mean" else x[:, 0]                       # [F, T, R, N]
    f_, t_, r_, n = x.shape
    m = n * cfg.pad
    w = make_window(cfg.window, n)
    prof = torch_range_spectrum(x, cfg.window, cfg.pad, centre=True)
    prof = prof.reshape(-1, m)                                                 # [V, M], V = F*T*R
    sigma = float(prof.abs().median()) / math.sqrt(math.log(2))
    flat = torch.cat([prof.reshape(-1), torch.zeros(1, dtype=prof.dtype, device=dev)])
    tx, rx = channel_positions(radar, world_T_radar, ref_T_world)
    if tx.shape[0] != f_:
        raise ValueError(f"{tx.shape[0]} poses for {f_} frames")
    tx_t = torch.as_tensor(tx, dtype=torch.float32, device=dev)                # [F, T, 3]
    rx_t = torch.as_tensor(rx, dtype=torch.float32, device=dev)                # [F, R, 3]
    wts = torch.as_tensor(aperture_taper(tx, rx, taper), dtype=torch.float32, device=dev)   # [V]
    bin_width = float(range_axis(radar, cfg.pad)[1])
    k_phase = 4 * np.pi / radar.wavelength
    rho = float(np.sum(w ** 2 * np.cos(2 * np.pi * (np.arange(n) - (n - 1) / 2) / m)) / np.sum(w ** 2))
    base = (torch.arange(f_ * t_ * r_, device=dev) * m)                        # [V]
    # float32 distances: 0.5 um at 4 m, 1e-3 rad of phase
    pts = torch.as_tensor(grid.points().reshape(-1, 3), dtype=torch.float32, device=dev)
    mag = torch.empty(len(pts), dtype=torch.float32)
    norm = torch.empty(len(pts), dtype=torch.float32)
    for a in range(0, len(pts), voxel_chunk):
        p = pts[a:a + voxel_chunk]                                             # [P, 3]
        d_tx = torch.cdist(p, tx_t.reshape(-1, 3)).reshape(len(p), f_, t_)     # [P, F, T]
        d_rx = torch.cdist(p, rx_t.reshape(-1, 3)).reshape(len(p), f_, r_)     # [P, F, R]
        d = ((d_tx[..., :, None] + d_rx[..., None, :]) * 0.5).reshape(len(p), -1)   # [P, V]
        b = d / bin_width
        i0 = torch.floor(b)
        frac = b - i0
        idx = base[None] + i0.long().clamp_(0, m - 2)
        s = torch.lerp(flat[idx], flat[idx + 1], frac.to(torch.complex64))    # [P, V] complex64
        if cfg.amplitude == "paper":
            amp = 1.0 / (4 * np.pi * d ** 2)
        elif cfg.amplitude == "compensated":
            amp = d * d
        else:
            amp = torch.ones_like(d)
        amp = amp * wts[None]
        corr = torch.polar(amp, -k_phase * d)                                  # [P, V]
        mag[a:a + voxel_chunk] = (s * corr).sum(1).abs().cpu()
        gain = 1 - 2 * (1 - rho) * frac * (1 - frac)                           # (1-f)^2 + f^2 + 2 f (1-f) rho
        norm[a:a + voxel_chunk] = torch.sqrt((amp * amp * gain).sum(1)).cpu()
    snr = mag / (sigma * norm + 1e-30)
    return ApertureImage(grid, mag.reshape(grid.shape).numpy(), snr.reshape(grid.shape).numpy(), int(f_ * t_ * r_))


def sharpness(image: np.ndarray) -> float:
    """Image sharpness sum |I|^4 / (sum |I|^2)^2 (the standard autofocus measure; larger = more focused)."""
    p = np.asarray(image, dtype=np.float64) ** 2
    return float((p ** 2).sum() / p.sum() ** 2)

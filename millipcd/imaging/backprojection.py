"""Per-frame backprojection (the paper's Algorithm 1) as a precomputed sparse operator.

Algorithm 1 and its pieces (profiles, the channels' terms w(d) a_v exp(-j 4 pi d / lambda), the noise floor,
detection) are :mod:`millipcd.imaging.bpcore`, shared with imaging along a trajectory
(:mod:`millipcd.imaging.aperture`). Here the channels are one frame's virtual channels (TX slot i, RX j) and the
grid lives in the radar frame: the antennas do not move in it, so d, the interpolation weights and the terms
are the same for every frame. They form a sparse matrix A [voxel, channel*bin] with 2 non-zeros per voxel and
channel (linear interpolation), and imaging a chunk of frames is one sparse-dense product A @ P.

Precision and repeatable output: ``image`` runs the product in float32 (half the time of float64),
``image(exact=True)`` in float64; the range FFT is float64 in both. Threaded float32 sums (MKL's sparse
product) may add in an order that depends on the thread count and memory alignment, and a voxel at a
detection threshold would then flip between runs. ``image_detect``, which the pipeline uses, therefore
decides in float64 (``bpcore.detect_exact``): its points and their values are those of
``detect(*image(adc, exact=True))``, whatever the thread count.
"""

from __future__ import annotations

import warnings

import numpy as np
import torch

from millipcd.imaging import bpcore
from millipcd.imaging.grid import ImagingConfig, PolarGrid
from millipcd.radar import RadarConfig
from millipcd.rangefft import range_axis


def array_taper(radar: RadarConfig, kind: str) -> np.ndarray:
    """float64 [V] channel weights summing to 1: ``bpcore.hann_taper`` over one frame's virtual array
    (``radar.virtual_positions``; the IWR6843ISK's 2 rows leave elevation untapered)."""
    return bpcore.hann_taper(radar.virtual_positions, kind)


class Backprojector:
    """Backprojection of frames of ADC data onto a PolarGrid, with per-frame detection.

    ``image(adc)`` takes complex64 [F, loop, tx, rx, sample] and returns (magnitude float32 [F, Nr, Na, Ne],
    snr float32 [F, Nr, Na, Ne]); ``detect(mag, snr)`` returns the boolean point mask of the same shape.
    """

    def __init__(self, radar: RadarConfig, config: ImagingConfig | None = None, device="cpu"):
        self.radar = radar
        self.config = config or ImagingConfig()
        self.device = torch.device(device)
        self.grid = PolarGrid.from_config(radar, self.config)
        self._build()

    def _build(self):
        radar, cfg, grid = self.radar, self.config, self.grid
        n, pad = radar.num_samples, cfg.pad
        m = n * pad
        p = grid.points().reshape(-1, 3)                                                # [P, 3]
        tx = radar.tx_positions[list(radar.tx_order)][None]                             # [1, T, 3]
        d = bpcore.distances(p, tx, radar.rx_positions[None])                           # [P, V]
        v = d.shape[1]
        i0, frac, corr = bpcore.channel_terms(d, float(range_axis(radar, pad)[1]), m, radar.wavelength,
                                              cfg.amplitude, array_taper(radar, cfg.array_taper))
        cols = np.stack([i0, i0 + 1], axis=-1) + (np.arange(v) * m)[None, :, None]      # [P, V, 2]
        vals = bpcore.interpolation(corr, frac)                                         # [P, V, 2]
        # int32 indices: the sparse product then passes them to MKL as they are (int64 costs a conversion)
        self._cols = torch.as_tensor(cols.reshape(len(p), 2 * v), dtype=torch.int32, device=self.device)
        self._vals = torch.as_tensor(vals.reshape(len(p), 2 * v), dtype=torch.complex128, device=self.device)
        self._crow = torch.arange(0, len(p) * 2 * v + 1, 2 * v, dtype=torch.int32, device=self.device)
        self._size = (len(p), v * m)
        self._matrices = {}
        norm = bpcore.noise_norm(corr, frac, bpcore.bin_correlation(cfg.window, n, pad))
        self._rows = bpcore.RowBounds.of(grid.shape, torch.as_tensor(norm, dtype=torch.float32, device=self.device),
                                         torch.as_tensor(np.abs(vals).reshape(len(p), -1).sum(1), device=self.device),
                                         terms=2 * v)
        self._row_norm = self._rows.norm
        self._l1 = self._rows.l1
        self.nnz = int(self._vals.numel())

    # ---- per-chunk processing ------------------------------------------------------------------
    def profiles(self, adc) -> torch.Tensor:
        """complex64 [F, loop, tx, rx, sample] -> phase-centred range profiles complex128 [F, V, M]."""
        prof = bpcore.range_profiles(adc, self.config, self.device)
        return prof.reshape(prof.shape[0], -1, prof.shape[-1])

    def _matrix(self, dtype) -> tuple[torch.Tensor, torch.Tensor]:
        """The operator A as two real CSR matrices (real and imaginary part) [P, V*M] of ``dtype``."""
        if dtype not in self._matrices:
            def csr(x):
                with warnings.catch_warnings():   # "sparse CSR support is in beta": it is what we want
                    warnings.simplefilter("ignore", UserWarning)
                    return torch.sparse_csr_tensor(self._crow, self._cols.reshape(-1), x.reshape(-1).to(dtype),
                                                   size=self._size, device=self.device)
            self._matrices[dtype] = (csr(self._vals.real), csr(self._vals.imag))
        return self._matrices[dtype]

    def image(self, adc, exact: bool = False) -> tuple[torch.Tensor, torch.Tensor]:
        """(magnitude, snr), each float32 [F, Nr, Na, Ne], for ADC frames complex64 [F, loop, tx, rx, sample].

        The product runs in float32 (``exact``: float64, then rounded to float32); see the module docstring."""
        prof = self.profiles(adc)                                              # [F, V, M]
        mag, snr, _, _ = self._image(prof.reshape(prof.shape[0], -1), exact)
        shape = (prof.shape[0],) + self.grid.shape
        return mag.reshape(shape), snr.reshape(shape)

    def _image(self, flat: torch.Tensor, exact: bool):
        """flat: profiles complex128 [F, V*M] -> (mag float32 [F, P], snr float32 [F, P], sigma float64 [F],
        largest profile magnitude float64 [F])."""
        sigma, level = bpcore.noise_floor(flat)
        dtype = torch.float64 if exact else torch.float32
        a_re, a_im = self._matrix(dtype)
        pr = flat.real.T.to(dtype).contiguous()
        pi = flat.imag.T.to(dtype).contiguous()
        im_re = a_re @ pr - a_im @ pi                                          # [P, F]
        im_im = a_re @ pi + a_im @ pr
        if exact:
            mag = torch.sqrt(im_re ** 2 + im_im ** 2).T                        # [F, P] float64
            return mag.float(), bpcore.snr_of(mag, sigma, self._row_norm).float(), sigma, level
        mag = torch.hypot(im_re, im_im).T.contiguous()
        return mag, bpcore.snr_of(mag, sigma, self._row_norm), sigma, level

    def _exact_at(self, flat, sigma, fi, vox):
        """float64 (mag, snr), rounded to float32 [K], of voxels ``vox`` [K] of frames ``fi`` [K]."""
        x = flat[fi[:, None], self._cols[vox].long()]                          # [K, 2V] complex128
        mag = (self._vals[vox] * x).sum(dim=1).abs()
        snr = mag / (sigma[fi] * self._row_norm[vox].double() + 1e-30)
        return mag.float(), snr.float()

    def image_detect(self, adc) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(magnitude, snr, point mask), each [F, Nr, Na, Ne], as ``detect(*image(adc, exact=True))`` gives them.

        The image is computed in float32 and the decisions in float64 (``bpcore.detect_exact``): the mask,
        and the magnitude and SNR at every detected voxel, are the float64 path's. Elsewhere the magnitude
        and SNR are float32's.
        """
        prof = self.profiles(adc)
        f = prof.shape[0]
        flat = prof.reshape(f, -1)
        mag, snr, sigma, level = self._image(flat, exact=False)               # [F, P]
        keep = bpcore.detect_exact(mag, snr, sigma, level, self._rows, self.config,
                                   lambda fi, vox: self._exact_at(flat, sigma, fi, vox))
        shape = (f,) + self.grid.shape
        return mag.reshape(shape), snr.reshape(shape), keep.reshape(shape)

    def detect(self, mag: torch.Tensor, snr: torch.Tensor) -> torch.Tensor:
        """Boolean point mask [F, Nr, Na, Ne] from the rules of ImagingConfig (``bpcore.detect``)."""
        return bpcore.detect(mag, snr, self.config)

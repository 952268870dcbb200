"""Time-domain backprojection (the paper's Algorithm 1) as a precomputed sparse operator.

For voxel p and virtual channel v = (TX slot i, RX j), Algorithm 1 samples the range profile of v at the
voxel's distance d = (|p - tx_i| + |p - rx_j|) / 2 (one-way equivalent of the exact bistatic path), applies
the correction w(d) exp(-j 4 pi d / lambda), and sums coherently over the channels. The grid lives in the
radar frame and the antennas do not move in it, so d, the interpolation weights and the correction are
the same for every frame: they form a sparse matrix A [voxel, channel*bin] with 2 non-zeros per voxel and
channel (linear interpolation), and imaging a chunk of frames is one sparse-dense product A @ P.

Repeatable output: the range FFT and the product run in float64 and the image is rounded to float32
before detection. Threaded float32 sums (MKL's sparse product, its FFT) may add in an order that depends
on the thread count and memory alignment, and a voxel at the detection threshold then flips between
runs; in float64 such differences are ~1e-16 relative and vanish in the rounding to float32.

Phase reference: the range FFT is taken over sample indices n = 0..N-1, which gives a tone at fractional
bin f the phase ramp exp(-j 2 pi f (N-1)/2) across bins. Multiplying bin k by exp(+j 2 pi k (N-1) / (2M))
(M = N*pad) makes the main lobe real-valued, so linear interpolation between bins is phase-coherent and
the remaining phase of a reflector at d is 4 pi d / lambda with lambda at the centre of the sampled sweep
(``RadarConfig.wavelength``): exactly what the correction removes.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import torch

from millipcd.imaging.grid import ImagingConfig, PolarGrid
from millipcd.imaging.range import torch_range_spectrum
from millipcd.radar import RadarConfig
from millipcd.rangefft import make_window, range_axis


def array_taper(radar: RadarConfig, kind: str) -> np.ndarray:
    """float64 [V] channel weights summing to 1: a Hann taper over the virtual array's azimuth (y) extent.

    Without it an 8-element aperture has -13 dB sidelobes, which the detector turns into ghost points at
    the reflector's range; the Hann taper lowers them to about -30 dB for a 1.6x wider main lobe.
    """
    v = radar.num_virtual
    if kind == "none":
        return np.full(v, 1.0 / v)
    y = radar.virtual_positions[:, 1]
    lo, hi = y.min(), y.max()
    step = np.min(np.diff(np.unique(y))) if len(np.unique(y)) > 1 else 1.0
    w = 0.5 - 0.5 * np.cos(2 * np.pi * (y - lo + step) / (hi - lo + 2 * step))
    return w / w.sum()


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
        bin_width = range_axis(radar, pad)[1]
        p = grid.points().reshape(-1, 1, 3)                                   # [P, 1, 3]
        tx = radar.tx_positions[list(radar.tx_order)]                          # [T, 3]
        rx = radar.rx_positions                                                # [R, 3]
        d_tx = np.linalg.norm(p - tx[None], axis=-1)                           # [P, T]
        d_rx = np.linalg.norm(p - rx[None], axis=-1)                           # [P, R]
        d = (d_tx[:, :, None] + d_rx[:, None, :]).reshape(len(p), -1) / 2      # [P, V]
        v = d.shape[1]
        b = d / bin_width
        i0 = np.floor(b).astype(np.int64)
        frac = b - i0
        if i0.max() + 1 >= m:
            raise ValueError("imaging grid reaches beyond the last range bin")
        if cfg.amplitude == "paper":
            amp = 1.0 / (4 * np.pi * d ** 2)
        elif cfg.amplitude == "compensated":
            amp = d ** 2
        else:
            amp = np.ones_like(d)
        corr = amp * np.exp(-1j * 4 * np.pi * d / radar.wavelength) * array_taper(radar, cfg.array_taper)[None]
        cols = np.stack([i0, i0 + 1], axis=-1) + (np.arange(v) * m)[None, :, None]   # [P, V, 2]
        vals = np.stack([corr * (1 - frac), corr * frac], axis=-1)                    # [P, V, 2]
        nnz_row = 2 * v
        crow = torch.arange(0, len(p) * nnz_row + 1, nnz_row, dtype=torch.int64)
        col = torch.as_tensor(cols.reshape(-1))
        vals = vals.reshape(-1)
        size = (len(p), v * m)
        def csr(x):
            with warnings.catch_warnings():   # "sparse CSR support is in beta": it is what we want, say it once here
                warnings.simplefilter("ignore", UserWarning)
                return torch.sparse_csr_tensor(crow, col, torch.as_tensor(x, dtype=torch.float64), size=size,
                                               device=self.device)

        self._a_re, self._a_im = csr(vals.real), csr(vals.imag)
        # Noise std of each voxel per unit noise std of a profile bin. Channels have independent noise, but
        # neighbouring bins of a zero-padded FFT are correlated (rho): interpolating between them keeps
        # (1-f)^2 + f^2 + 2 f (1-f) rho of the variance, not (1-f)^2 + f^2.
        w = make_window(cfg.window, n)
        centred = np.arange(n) - (n - 1) / 2
        rho = float(np.sum(w ** 2 * np.cos(2 * np.pi * centred / m)) / np.sum(w ** 2))
        gain = (1 - frac) ** 2 + frac ** 2 + 2 * frac * (1 - frac) * rho                     # [P, V]
        self._row_norm = torch.as_tensor(np.sqrt((np.abs(corr) ** 2 * gain).sum(1)), dtype=torch.float32,
                                         device=self.device)
        self.nnz = int(len(vals))

    # ---- per-chunk processing ------------------------------------------------------------------
    def profiles(self, adc) -> torch.Tensor:
        """complex64 [F, loop, tx, rx, sample] -> phase-centred range profiles complex128 [F, V, M]."""
        x = torch.as_tensor(adc).to(self.device, torch.complex128)
        x = x.mean(dim=1) if self.config.loops == "mean" else x[:, 0]          # [F, T, R, N]
        prof = torch_range_spectrum(x, self.config.window, self.config.pad, centre=True)
        return prof.reshape(x.shape[0], -1, prof.shape[-1])

    def image(self, adc) -> tuple[torch.Tensor, torch.Tensor]:
        """(magnitude, snr), each float32 [F, Nr, Na, Ne], for ADC frames complex64 [F, loop, tx, rx, sample]."""
        prof = self.profiles(adc)                                              # [F, V, M]
        f = prof.shape[0]
        # Robust noise floor of each frame: median bin magnitude; for complex Gaussian noise of std s the
        # magnitude's median is s*sqrt(ln 2). Reflections bias it upwards, which only makes rule 1 stricter.
        sigma = prof.abs().reshape(f, -1).median(dim=1).values / math.sqrt(math.log(2))
        pr = prof.real.reshape(f, -1).T.contiguous()
        pi = prof.imag.reshape(f, -1).T.contiguous()
        im_re = self._a_re @ pr - self._a_im @ pi                             # [P, F]
        im_im = self._a_re @ pi + self._a_im @ pr
        mag = torch.sqrt(im_re ** 2 + im_im ** 2).T                            # [F, P] float64
        snr = mag / (sigma[:, None] * self._row_norm[None].double() + 1e-30)
        shape = (f,) + self.grid.shape
        return mag.float().reshape(shape), snr.float().reshape(shape)

    def detect(self, mag: torch.Tensor, snr: torch.Tensor) -> torch.Tensor:
        """Boolean point mask [F, Nr, Na, Ne] from the rules of ImagingConfig."""
        cfg = self.config
        keep = snr >= 10 ** (cfg.snr_db / 20)
        peak = mag.reshape(mag.shape[0], -1).max(dim=1).values
        keep &= mag >= (peak * 10 ** (-cfg.dynamic_range_db / 20))[:, None, None, None]
        if cfg.peaks:
            keep &= self._is_local_max(mag, keep)
        return keep

    def _is_local_max(self, mag: torch.Tensor, candidates: torch.Tensor) -> torch.Tensor:
        """mag >= all 26 neighbours, evaluated only at the (few) candidate voxels; a dense 3x3x3 max-pool
        costs more than the backprojection itself."""
        f, nr, na, ne = mag.shape
        padded = torch.nn.functional.pad(mag, (1, 1, 1, 1, 1, 1), value=float("-inf")).reshape(f, -1)
        fi, r, a, e = torch.nonzero(candidates, as_tuple=True)
        sa, se = ne + 2, 1
        sr = (na + 2) * (ne + 2)
        centre = (r + 1) * sr + (a + 1) * sa + (e + 1) * se
        offsets = torch.tensor([dr * sr + da * sa + de * se for dr in (-1, 0, 1) for da in (-1, 0, 1)
                                for de in (-1, 0, 1)], device=mag.device)
        neighbours = padded[fi[:, None], centre[:, None] + offsets[None]]            # [K, 27]
        out = torch.zeros_like(candidates)
        out[fi, r, a, e] = mag[fi, r, a, e] >= neighbours.max(dim=1).values
        return out

"""Time-domain backprojection (the paper's Algorithm 1) as a precomputed sparse operator.

For voxel p and virtual channel v = (TX slot i, RX j), Algorithm 1 samples the range profile of v at the
voxel's distance d = (|p - tx_i| + |p - rx_j|) / 2 (one-way equivalent of the exact bistatic path), applies
the correction w(d) exp(-j 4 pi d / lambda), and sums coherently over the channels. The grid lives in the
radar frame and the antennas do not move in it, so d, the interpolation weights and the correction are
the same for every frame: they form a sparse matrix A [voxel, channel*bin] with 2 non-zeros per voxel and
channel (linear interpolation), and imaging a chunk of frames is one sparse-dense product A @ P.

Precision and repeatable output: ``image`` runs the product in float32 (half the time of float64),
``image(exact=True)`` in float64; the range FFT is float64 in both. Threaded float32 sums (MKL's sparse
product) may add in an order that depends on the thread count and memory alignment, and a voxel at a
detection threshold would then flip between runs. ``image_detect``, which the pipeline uses, therefore
recomputes in float64 every voxel whose decision float32's error bound could change (close to a threshold,
to the frame's peak or to a neighbour in the local-maximum test) and every detected voxel: its points and
their values are those of ``detect(*image(adc, exact=True))``, whatever the thread count.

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
        # int32 indices: the sparse product then passes them to MKL as they are (int64 costs a conversion)
        self._cols = torch.as_tensor(cols.reshape(len(p), 2 * v), dtype=torch.int32, device=self.device)
        self._vals = torch.as_tensor(vals.reshape(len(p), 2 * v), dtype=torch.complex128, device=self.device)
        self._crow = torch.arange(0, len(p) * 2 * v + 1, 2 * v, dtype=torch.int32, device=self.device)
        self._size = (len(p), v * m)
        self._matrices = {}
        # Noise std of each voxel per unit noise std of a profile bin. Channels have independent noise, but
        # neighbouring bins of a zero-padded FFT are correlated (rho): interpolating between them keeps
        # (1-f)^2 + f^2 + 2 f (1-f) rho of the variance, not (1-f)^2 + f^2.
        w = make_window(cfg.window, n)
        centred = np.arange(n) - (n - 1) / 2
        rho = float(np.sum(w ** 2 * np.cos(2 * np.pi * centred / m)) / np.sum(w ** 2))
        gain = (1 - frac) ** 2 + frac ** 2 + 2 * frac * (1 - frac) * rho                     # [P, V]
        self._row_norm = torch.as_tensor(np.sqrt((np.abs(corr) ** 2 * gain).sum(1)), dtype=torch.float32,
                                         device=self.device)
        # Float32 error bounds (image_detect): |A_j . x| rounds with an error below _GAMMA * sum_k |A_jk| max|x|.
        l1 = np.abs(vals).reshape(len(p), -1).sum(1)                                          # [P]
        self._l1 = torch.as_tensor(l1, dtype=torch.float32, device=self.device)
        self._l1_box = self._box_max(self._l1.reshape((1,) + grid.shape)).reshape(-1)       # over the 3x3x3
        self._l1_max = float(l1.max())
        self._l1_per_norm_max = float((l1 / self._row_norm.double().cpu().numpy()).max())
        self.nnz = int(self._vals.numel())

    # ---- per-chunk processing ------------------------------------------------------------------
    def profiles(self, adc) -> torch.Tensor:
        """complex64 [F, loop, tx, rx, sample] -> phase-centred range profiles complex128 [F, V, M]."""
        x = torch.as_tensor(adc).to(self.device, torch.complex128)
        x = x.mean(dim=1) if self.config.loops == "mean" else x[:, 0]          # [F, T, R, N]
        prof = torch_range_spectrum(x, self.config.window, self.config.pad, centre=True)
        return prof.reshape(x.shape[0], -1, prof.shape[-1])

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
        # Robust noise floor of each frame: median bin magnitude; for complex Gaussian noise of std s the
        # magnitude's median is s*sqrt(ln 2). Reflections bias it upwards, which only makes rule 1 stricter.
        level = flat.abs()
        sigma = level.median(dim=1).values / math.sqrt(math.log(2))
        dtype = torch.float64 if exact else torch.float32
        a_re, a_im = self._matrix(dtype)
        pr = flat.real.T.to(dtype).contiguous()
        pi = flat.imag.T.to(dtype).contiguous()
        im_re = a_re @ pr - a_im @ pi                                          # [P, F]
        im_im = a_re @ pi + a_im @ pr
        if exact:
            mag = torch.sqrt(im_re ** 2 + im_im ** 2).T                        # [F, P] float64
            snr = mag / (sigma[:, None] * self._row_norm[None].double() + 1e-30)
            return mag.float(), snr.float(), sigma, level.max(dim=1).values
        mag = torch.hypot(im_re, im_im).T.contiguous()
        snr = mag / (sigma[:, None].float() * self._row_norm[None] + 1e-30)
        return mag, snr, sigma, level.max(dim=1).values

    def _exact_at(self, flat, sigma, fi, vox):
        """float64 (mag, snr), rounded to float32 [K], of voxels ``vox`` [K] of frames ``fi`` [K]."""
        x = flat[fi[:, None], self._cols[vox].long()]                          # [K, 2V] complex128
        mag = (self._vals[vox] * x).sum(dim=1).abs()
        snr = mag / (sigma[fi] * self._row_norm[vox].double() + 1e-30)
        return mag.float(), snr.float()

    def image_detect(self, adc) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(magnitude, snr, point mask), each [F, Nr, Na, Ne], as ``detect(*image(adc, exact=True))`` gives them.

        The image is computed in float32. Its error at voxel j is below e_j = _GAMMA * l1_j * max|profile|
        + 4 u |I_j| (l1_j: the sum of the magnitudes of row j of A; u: float32's unit roundoff), whatever
        the order of the sums. Every voxel whose decision an error that size could change (within e of a
        threshold, of the frame's peak, or of a neighbour in the local-maximum test), and every detected
        voxel, is recomputed in float64, so the mask, and the magnitude and SNR at every detected voxel, are
        the float64 path's. Elsewhere the magnitude and SNR are float32's.
        """
        prof = self.profiles(adc)
        f = prof.shape[0]
        flat = prof.reshape(f, -1)
        mag, snr, sigma, level = self._image(flat, exact=False)               # [F, P]
        bound = (_GAMMA * level).float()[:, None]                             # [F, 1]: e_j = bound * l1_j + ...
        sig = sigma.float()[:, None]

        def refine(fi, vox):
            if len(fi):
                mag[fi, vox], snr[fi, vox] = self._exact_at(flat, sigma, fi, vox)

        # The voxels within 2 e_max of the frame's peak hold the float64 peak (a frame of zeros is exact).
        peak = mag.max(dim=1, keepdim=True).values
        e_max = bound * self._l1_max + 4 * _U * peak
        refine(*torch.nonzero((mag >= peak - 2 * e_max) & (peak > 0), as_tuple=True))
        snr_min, mag_min = self._thresholds(mag)
        # Rules 1 and 2: the voxels that may pass them, then those that pass or fail by less than e_j are
        # recomputed.
        e_snr = bound / sig * self._l1_per_norm_max + 8 * _U * snr_min
        fi, vox = torch.nonzero((snr >= snr_min - e_snr) & (mag >= mag_min - e_max), as_tuple=True)
        m, s, mmin = mag[fi, vox], snr[fi, vox], mag_min[fi, 0]
        e_m = bound[fi, 0] * self._l1[vox] + 4 * _U * m
        e_s = e_m / (sig[fi, 0] * self._row_norm[vox]) + 4 * _U * s
        near = ((s - snr_min).abs() <= e_s) | ((m - mmin).abs() <= e_m)
        refine(fi[near], vox[near])
        cand = (snr[fi, vox] >= snr_min) & (mag[fi, vox] >= mmin)
        fi, vox = fi[cand], vox[cand]
        if self.config.peaks:
            grid_mag = mag.reshape((f,) + self.grid.shape)
            box = self._box_max(grid_mag).reshape(f, -1)
            m, b = mag[fi, vox], box[fi, vox]
            top = m >= b
            b[top] = self._neighbour_max(grid_mag, fi[top], vox[top])   # the largest neighbour
            # a voxel and its largest neighbour closer than their two errors
            close = (m - b).abs() <= bound[fi, 0] * (self._l1[vox] + self._l1_box[vox]) + 4 * _U * (m + b)
            if close.any():
                refine(*self._neighbourhood(fi[close], vox[close]))
                frames = torch.unique(fi[close])
                box[frames] = self._box_max(grid_mag[frames]).reshape(len(frames), -1)
            local = mag[fi, vox] >= box[fi, vox]
            fi, vox = fi[local], vox[local]
        refine(fi, vox)
        keep = torch.zeros(mag.shape, dtype=torch.bool, device=mag.device)
        keep[fi, vox] = True
        shape = (f,) + self.grid.shape
        return mag.reshape(shape), snr.reshape(shape), keep.reshape(shape)

    def _thresholds(self, mag: torch.Tensor):
        """Rules 1 and 2: the least SNR (a number) and the least magnitude of each frame, float32 [F, 1]."""
        cfg = self.config
        peak = mag.reshape(mag.shape[0], -1).max(dim=1).values
        return 10 ** (cfg.snr_db / 20), (peak * 10 ** (-cfg.dynamic_range_db / 20))[:, None]

    def detect(self, mag: torch.Tensor, snr: torch.Tensor) -> torch.Tensor:
        """Boolean point mask [F, Nr, Na, Ne] from the rules of ImagingConfig."""
        f = mag.shape[0]
        snr_min, mag_min = self._thresholds(mag)
        keep = (snr.reshape(f, -1) >= snr_min) & (mag.reshape(f, -1) >= mag_min)
        if self.config.peaks:
            keep = keep.reshape(mag.shape) & self._is_local_max(mag, keep.reshape(mag.shape))
        return keep.reshape(mag.shape)

    def _is_local_max(self, mag: torch.Tensor, candidates: torch.Tensor) -> torch.Tensor:
        """mag >= all 26 neighbours, at the candidate voxels (False elsewhere)."""
        return candidates & (mag >= self._box_max(mag))

    @staticmethod
    def _box_max(mag: torch.Tensor) -> torch.Tensor:
        """Maximum over each voxel's 3x3x3 neighbourhood (itself included) of mag [F, Nr, Na, Ne], same shape.
        Separable: three passes of two elementwise maxima over shifted views, ~20x faster on CPU than
        max_pool3d (and than gathering the neighbours of every candidate voxel)."""
        x = torch.nn.functional.pad(mag, (1, 1, 1, 1, 1, 1), value=float("-inf"))
        x = torch.maximum(torch.maximum(x[:, :-2], x[:, 1:-1]), x[:, 2:])
        x = torch.maximum(torch.maximum(x[:, :, :-2], x[:, :, 1:-1]), x[:, :, 2:])
        return torch.maximum(torch.maximum(x[..., :-2], x[..., 1:-1]), x[..., 2:])

    def _neighbour_max(self, mag: torch.Tensor, fi: torch.Tensor, vox: torch.Tensor) -> torch.Tensor:
        """Largest of the 26 neighbours [K] of voxels ``vox`` [K] (flat indices) of frames ``fi`` [K] of mag
        [F, Nr, Na, Ne]; -inf outside the grid."""
        f, nr, na, ne = mag.shape
        padded = torch.nn.functional.pad(mag, (1, 1, 1, 1, 1, 1), value=float("-inf")).reshape(-1)
        sa, sr, sf = ne + 2, (na + 2) * (ne + 2), (nr + 2) * (na + 2) * (ne + 2)
        r, a, e = vox // (na * ne), (vox // ne) % na, vox % ne
        centre = fi * sf + (r + 1) * sr + (a + 1) * sa + (e + 1)
        offsets = torch.tensor([dr * sr + da * sa + de for dr in (-1, 0, 1) for da in (-1, 0, 1)
                                for de in (-1, 0, 1) if (dr, da, de) != (0, 0, 0)], device=mag.device)
        nb = padded.index_select(0, (centre[:, None] + offsets[None]).reshape(-1))     # 1-D: fastest gather
        return nb.reshape(-1, 26).max(dim=1).values

    def _neighbourhood(self, fi: torch.Tensor, vox: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(frame, flat voxel) [K'] of the voxels of the 3x3x3 neighbourhoods of ``vox`` [K] inside the grid."""
        nr, na, ne = self.grid.shape
        r, a, e = vox // (na * ne), (vox // ne) % na, vox % ne
        d = torch.tensor([(dr, da, de) for dr in (-1, 0, 1) for da in (-1, 0, 1) for de in (-1, 0, 1)],
                         device=vox.device)
        rr, aa, ee = r[:, None] + d[:, 0], a[:, None] + d[:, 1], e[:, None] + d[:, 2]          # [K, 27]
        inside = (rr >= 0) & (rr < nr) & (aa >= 0) & (aa < na) & (ee >= 0) & (ee < ne)
        return fi[:, None].expand_as(rr)[inside], ((rr * na + aa) * ne + ee)[inside]


# float32's unit roundoff, and a bound on the relative error of a float32 sum of a row of A's 24 complex terms
# (2 x 24 real products per part, each input rounded to float32, in any order: under 60 u; 100 u kept).
_U = 2.0 ** -24
_GAMMA = 100 * _U

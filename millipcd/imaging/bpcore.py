"""The backprojection core (Algorithm 1): the pieces that per-frame imaging (``Backprojector``) and imaging
along a trajectory (``image_aperture``) share, so that both compute one image the same way.

For voxel p and channel (TX at tx, RX at rx), the (loop-averaged, windowed, zero-padded, phase-centred)
range profile X of the channel is sampled at the one-way equivalent of the bistatic path
d = (|p - tx| + |p - rx|) / 2, at fractional bin b = d / bin_width (a reflector at range R sits at bin
2 R S M / (c fs), the beat frequency 2 R S / c; ``millipcd.rangefft``), by linear interpolation between
bins i0 = floor(b) and i0 + 1, and multiplied by the channel's term w(d) a_v exp(-j 4 pi d / lambda)
(amplitude weight w, taper a_v over the aperture, lambda at the centre of the sampled sweep). The image
is the coherent sum over channels; its phase slopes across the aperture are what place a reflector in angle.

Precision: the profiles and every geometric term are float64; the image is summed in float32 (the terms
and profiles rounded to float32), and detection decides in float64: ``detect_exact`` recomputes in
float64 every voxel whose decision float32's error bound could change, and every detected voxel. Its
points are those of ``detect`` on the float64 image, whatever the order of float32's sums.

Detection (``ImagingConfig``): SNR against the noise that the same backprojection makes of the profiles'
noise floor (:func:`noise_floor`, :func:`noise_norm`), dynamic range to the image's peak, 3x3x3 local
maximum. Arrays of images are [F, P] (F images of P voxels; an aperture image is F = 1) or
[F, Nr, Na, Ne].
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
import torch

from millipcd.imaging.grid import ImagingConfig
from millipcd.imaging.range import torch_range_spectrum
from millipcd.rangefft import make_window

# float32's unit roundoff
_U = 2.0 ** -24


def gamma(terms: int) -> float:
    """Bound on the relative error, against sum_k |a_k| max|x|, of a float32 sum of ``terms`` complex products
    a_k x_k (each real part: 2 ``terms`` real products, every input rounded to float32, added in any order:
    under (2 terms + 12) u; (4 terms + 4) u kept, 100 u for the 24 terms of one frame of 12 channels)."""
    return (4 * terms + 4) * _U


# ---- profiles ----------------------------------------------------------------------------------
def range_profiles(adc, config: ImagingConfig, device="cpu") -> torch.Tensor:
    """complex64 [F, loop, tx, rx, sample] (anything ``np.asarray`` takes, or a tensor) -> the phase-centred
    range profiles complex128 [F, tx, rx, M] (M = sample * pad): loops averaged (``config.loops``),
    ``config.window``, zero-padded FFT in float64 (:func:`millipcd.imaging.range.torch_range_spectrum`)."""
    x = torch.as_tensor(adc if isinstance(adc, torch.Tensor) else np.asarray(adc))
    if x.ndim != 5:
        raise ValueError(f"adc must be [frame, loop, tx, rx, sample], got shape {tuple(x.shape)}")
    x = x.to(torch.device(device), torch.complex128)
    x = x.mean(dim=1) if config.loops == "mean" else x[:, 0]                 # [F, T, R, N]
    return torch_range_spectrum(x, config.window, config.pad, centre=True)


def noise_floor(flat: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(sigma float64 [F], largest magnitude float64 [F]) of profiles ``flat`` complex128 [F, K].

    sigma is the robust noise std of a bin: the median bin magnitude over sqrt(ln 2) (for complex Gaussian
    noise of std s the magnitude's median is s sqrt(ln 2)). Reflections bias it upwards, which only makes
    the SNR rule stricter."""
    level = flat.abs()
    return level.median(dim=1).values / math.sqrt(math.log(2)), level.max(dim=1).values


def bin_correlation(window: str, n: int, pad: int) -> float:
    """Correlation rho of the noise in neighbouring bins of a zero-padded (M = n pad) FFT of ``n`` windowed
    samples: sum w^2 cos(2 pi (k - (n-1)/2) / M) / sum w^2."""
    w = make_window(window, n)
    m = n * pad
    return float(np.sum(w ** 2 * np.cos(2 * np.pi * (np.arange(n) - (n - 1) / 2) / m)) / np.sum(w ** 2))


# ---- the channels' terms ----------------------------------------------------------------------
def hann_taper(centres: np.ndarray, kind: str = "hann") -> np.ndarray:
    """float64 [V] weights summing to 1 for channels whose phase centres (tx + rx) / 2 are ``centres``
    float64 [V, 3] [m]: a separable Hann taper, 0.5 - 0.5 cos(2 pi (c - lo) / (hi - lo)) (zero at the two
    ends, ``np.hanning``'s convention), over the aperture's y (azimuth) and z (elevation) extents, each axis
    with at least 3 distinct positions (1 um apart). It lowers an aperture's sidelobes from -13 dB to about
    -31 dB; without it the detector turns sidelobes into ghost points."""
    w = np.ones(len(centres))
    if kind == "hann":
        for k in (1, 2):
            c = centres[:, k]
            if np.count_nonzero(np.diff(np.unique(c)) > 1e-6) < 2:
                continue
            w *= 0.5 - 0.5 * np.cos(2 * np.pi * (c - c.min()) / (c.max() - c.min()))
    elif kind != "none":
        raise ValueError(f"taper must be hann or none (got {kind!r})")
    return w / w.sum()


def distances(p: np.ndarray, tx: np.ndarray, rx: np.ndarray) -> np.ndarray:
    """float64 [P, V]: d = (|p - tx| + |p - rx|) / 2 [m] for voxels ``p`` [P, 3] and channels of ``tx``
    [G, T, 3] and ``rx`` [G, R, 3] (G antenna sets: frames), channel v = (g T + i) R + j. The geometry is
    numpy's: its square root is correctly rounded (torch's CPU one is not always), so that every term is
    the same to the last bit wherever it is computed."""
    d_tx = np.linalg.norm(p[:, None, None] - tx[None], axis=-1)                    # [P, G, T]
    d_rx = np.linalg.norm(p[:, None, None] - rx[None], axis=-1)                    # [P, G, R]
    return ((d_tx[..., :, None] + d_rx[..., None, :]) / 2).reshape(len(p), -1)


def channel_terms(d: np.ndarray, bin_width: float, m: int, wavelength: float, amplitude: str,
                  taper: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(i0 int64 [P, V], frac float64 [P, V], corr complex128 [P, V]) for distances ``d`` float64 [P, V] [m]:
    the bins i0, i0 + 1 and weight frac of the linear interpolation, and the term w(d) a_v exp(-j 4 pi d / lambda).

    w(d) (``ImagingConfig.amplitude``): "paper" 1 / (4 pi d^2), "compensated" (d / 1 m)^2, "none" 1.
    ``taper`` float64 [V]. ValueError if a voxel lies beyond the second-to-last of the ``m`` bins."""
    b = d / bin_width
    i0 = np.floor(b).astype(np.int64)
    frac = b - i0
    if i0.size and i0.max() + 1 >= m:
        raise ValueError("imaging grid reaches beyond the last range bin")
    if amplitude == "paper":
        amp = 1.0 / (4 * np.pi * d ** 2)
    elif amplitude == "compensated":
        amp = d ** 2
    else:
        amp = np.ones_like(d)
    return i0, frac, amp * np.exp(-1j * 4 * np.pi * d / wavelength) * taper[None]


def interpolation(corr: np.ndarray, frac: np.ndarray) -> np.ndarray:
    """complex128 [P, V, 2]: the weights of bins i0 and i0 + 1, corr (1 - frac) and corr frac."""
    out = np.empty(corr.shape + (2,), dtype=np.complex128)   # written in place: np.stack costs a copy
    np.multiply(corr, 1 - frac, out=out[..., 0])
    np.multiply(corr, frac, out=out[..., 1])
    return out


def noise_norm(corr: np.ndarray, frac: np.ndarray, rho: float) -> np.ndarray:
    """float64 [P]: noise std of each voxel per unit noise std of a profile bin. Channels have independent
    noise, but neighbouring bins are correlated (rho, :func:`bin_correlation`): interpolating between them
    keeps (1-f)^2 + f^2 + 2 f (1-f) rho of the variance, not (1-f)^2 + f^2."""
    gain = (1 - frac) ** 2 + frac ** 2 + 2 * frac * (1 - frac) * rho
    return np.sqrt((np.abs(corr) ** 2 * gain).sum(1))


def snr_of(mag: torch.Tensor, sigma: torch.Tensor, norm: torch.Tensor) -> torch.Tensor:
    """mag [F, P] over the backprojected noise floor: sigma [F] times norm [P] (in mag's precision)."""
    return mag / (sigma[:, None].to(mag.dtype) * norm[None].to(mag.dtype) + 1e-30)


# ---- detection ---------------------------------------------------------------------------------
def thresholds(mag: torch.Tensor, config: ImagingConfig):
    """Rules 1 and 2: the least SNR (a number) and the least magnitude of each image, [F, 1] in mag's dtype."""
    peak = mag.reshape(mag.shape[0], -1).max(dim=1).values
    return 10 ** (config.snr_db / 20), (peak * 10 ** (-config.dynamic_range_db / 20))[:, None]


def detect(mag: torch.Tensor, snr: torch.Tensor, config: ImagingConfig) -> torch.Tensor:
    """Boolean point mask [F, Nr, Na, Ne] of images mag, snr [F, Nr, Na, Ne] from the rules of ``config``."""
    f = mag.shape[0]
    snr_min, mag_min = thresholds(mag, config)
    keep = (snr.reshape(f, -1) >= snr_min) & (mag.reshape(f, -1) >= mag_min)
    if config.peaks:
        keep = is_local_max(mag, keep.reshape(mag.shape))
    return keep.reshape(mag.shape)


def is_local_max(mag: torch.Tensor, candidates: torch.Tensor) -> torch.Tensor:
    """mag >= all 26 neighbours, at the candidate voxels (False elsewhere); both [F, Nr, Na, Ne]."""
    return candidates & (mag >= box_max(mag))


def box_max(mag: torch.Tensor) -> torch.Tensor:
    """Maximum over each voxel's 3x3x3 neighbourhood (itself included) of mag [F, Nr, Na, Ne], same shape.
    Separable: three passes of two elementwise maxima over shifted views, ~20x faster on CPU than
    max_pool3d (and than gathering the neighbours of every candidate voxel)."""
    x = torch.nn.functional.pad(mag, (1, 1, 1, 1, 1, 1), value=float("-inf"))
    x = torch.maximum(torch.maximum(x[:, :-2], x[:, 1:-1]), x[:, 2:])
    x = torch.maximum(torch.maximum(x[:, :, :-2], x[:, :, 1:-1]), x[:, :, 2:])
    return torch.maximum(torch.maximum(x[..., :-2], x[..., 1:-1]), x[..., 2:])


def neighbour_max(mag: torch.Tensor, fi: torch.Tensor, vox: torch.Tensor) -> torch.Tensor:
    """Largest of the 26 neighbours [K] of voxels ``vox`` [K] (flat indices) of images ``fi`` [K] of mag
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


def neighbourhood(shape, fi: torch.Tensor, vox: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(image, flat voxel) [K'] of the voxels of the 3x3x3 neighbourhoods of ``vox`` [K] inside a grid of
    ``shape`` (Nr, Na, Ne)."""
    nr, na, ne = shape
    r, a, e = vox // (na * ne), (vox // ne) % na, vox % ne
    d = torch.tensor([(dr, da, de) for dr in (-1, 0, 1) for da in (-1, 0, 1) for de in (-1, 0, 1)],
                     device=vox.device)
    rr, aa, ee = r[:, None] + d[:, 0], a[:, None] + d[:, 1], e[:, None] + d[:, 2]          # [K, 27]
    inside = (rr >= 0) & (rr < nr) & (aa >= 0) & (aa < na) & (ee >= 0) & (ee < ne)
    return fi[:, None].expand_as(rr)[inside], ((rr * na + aa) * ne + ee)[inside]


@dataclass(frozen=True)
class RowBounds:
    """What float32's error bound needs of the operator's rows (one per voxel), float32 [P] on one device.

    norm: noise gain (:func:`noise_norm`); l1: sum of the magnitudes of the row's terms; l1_box: l1's
    maximum over each 3x3x3 neighbourhood; gamma: :func:`gamma` of the row's number of terms."""

    shape: tuple
    norm: torch.Tensor
    l1: torch.Tensor
    l1_box: torch.Tensor
    l1_max: float
    l1_per_norm_max: float
    gamma: float

    @classmethod
    def of(cls, shape, norm: torch.Tensor, l1: torch.Tensor, terms: int) -> "RowBounds":
        """From ``norm`` float32 [P] and ``l1`` float64 [P] of a grid of ``shape`` with ``terms`` terms a row."""
        l1_32 = l1.float()
        box = box_max(l1_32.reshape((1,) + tuple(shape))).reshape(-1)
        return cls(tuple(shape), norm, l1_32, box, float(l1.max()), float((l1 / norm.double()).max()), gamma(terms))


def detect_exact(mag: torch.Tensor, snr: torch.Tensor, sigma: torch.Tensor, level: torch.Tensor, rows: RowBounds,
                 config: ImagingConfig, exact_at: Callable) -> torch.Tensor:
    """The point mask [F, P] that ``detect`` gives on the float64 image, from float32 images ``mag``, ``snr``
    [F, P] (the float64 values are written into them where computed).

    ``sigma``, ``level``: float64 [F] noise floor and largest profile magnitude (:func:`noise_floor`);
    ``exact_at(fi, vox)``: the float64 (mag, snr), rounded to float32 [K], of voxels ``vox`` [K] of images
    ``fi`` [K]. The float32 image's error at voxel j is below e_j = gamma l1_j level + 4 u |I_j|, whatever the
    order of the sums. Every voxel whose decision an error that size could change (within e of a threshold,
    of the image's peak, or of a neighbour in the local-maximum test), and every detected voxel, is
    recomputed in float64, so the mask, and the magnitude and SNR at every detected voxel, are float64's.
    """
    f = mag.shape[0]
    bound = (rows.gamma * level).float()[:, None]                         # [F, 1]: e_j = bound * l1_j + ...
    sig = sigma.float()[:, None]

    def refine(fi, vox):
        if len(fi):
            mag[fi, vox], snr[fi, vox] = exact_at(fi, vox)

    # The voxels within 2 e_max of the image's peak hold the float64 peak (an image of zeros is exact).
    peak = mag.max(dim=1, keepdim=True).values
    e_max = bound * rows.l1_max + 4 * _U * peak
    refine(*torch.nonzero((mag >= peak - 2 * e_max) & (peak > 0), as_tuple=True))
    snr_min, mag_min = thresholds(mag, config)
    # Rules 1 and 2: the voxels that may pass them, then those that pass or fail by less than e_j are recomputed.
    e_snr = bound / sig * rows.l1_per_norm_max + 8 * _U * snr_min
    fi, vox = torch.nonzero((snr >= snr_min - e_snr) & (mag >= mag_min - e_max), as_tuple=True)
    m, s, mmin = mag[fi, vox], snr[fi, vox], mag_min[fi, 0]
    e_m = bound[fi, 0] * rows.l1[vox] + 4 * _U * m
    e_s = e_m / (sig[fi, 0] * rows.norm[vox]) + 4 * _U * s
    near = ((s - snr_min).abs() <= e_s) | ((m - mmin).abs() <= e_m)
    refine(fi[near], vox[near])
    cand = (snr[fi, vox] >= snr_min) & (mag[fi, vox] >= mmin)
    fi, vox = fi[cand], vox[cand]
    if config.peaks:
        grid_mag = mag.reshape((f,) + rows.shape)
        box = box_max(grid_mag).reshape(f, -1)
        m, b = mag[fi, vox], box[fi, vox]
        top = m >= b
        b[top] = neighbour_max(grid_mag, fi[top], vox[top])   # the largest neighbour
        # a voxel and its largest neighbour closer than their two errors
        close = (m - b).abs() <= bound[fi, 0] * (rows.l1[vox] + rows.l1_box[vox]) + 4 * _U * (m + b)
        if close.any():
            refine(*neighbourhood(rows.shape, fi[close], vox[close]))
            frames = torch.unique(fi[close])
            box[frames] = box_max(grid_mag[frames]).reshape(len(frames), -1)
        local = mag[fi, vox] >= box[fi, vox]
        fi, vox = fi[local], vox[local]
    refine(fi, vox)
    keep = torch.zeros(mag.shape, dtype=torch.bool, device=mag.device)
    keep[fi, vox] = True
    return keep

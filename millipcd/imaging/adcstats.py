"""Statistics of raw ADC frames that tell a real radar from a simulated one (numpy only).

Every function takes one frame, complex [loop, tx, rx, sample] in ADC counts (a Capture's ``adc[i]``), and
returns one figure. Conventions, shared by all of them:

- range profile: the project's range FFT (``millipcd.rangefft``: Hann window, normalised by the window sum)
  in units of full scale ``full_scale`` (2^15 for the 16-bit ADC), so that a complex tone ``A exp(j 2 pi k n / N)`` of amplitude
  ``A`` counts at an integer bin ``k`` reads ``20 log10(A / full_scale)`` dBFS at bin ``k``;
- "per chirp": the profile of each chirp and channel on its own; "coherent": the loops summed first
  (mean over loops, so that a static tone keeps its dBFS and zero-mean noise drops by 10 log10(L));
- peak/median: the largest bin over the median bin of one profile [dB]; the figure is the median of that
  over chirps and channels;
- ``samples``: how many leading samples of each chirp to use (``None``: all), to leave out corrupt ones.

``benchmarks/real_vs_sim.py`` prints them for real recordings and simulated frames of the same radar.
"""

from __future__ import annotations

import numpy as np

from millipcd import rangefft

FULL_SCALE = 2.0 ** 15


def _frame(x, samples=None) -> np.ndarray:
    x = np.asarray(x)
    if x.ndim != 4:
        raise ValueError(f"expected one frame [loop, tx, rx, sample], got shape {x.shape}")
    return x[..., :samples].astype(np.complex128) if samples else x.astype(np.complex128)


def range_spectrum(x, full_scale: float = FULL_SCALE, pad: int = 1) -> np.ndarray:
    """complex128 [..., bin]: the range FFT (:func:`millipcd.rangefft.range_spectrum`, Hann) of chirps ``x``
    [..., sample] in units of ``full_scale`` (see module); ``pad``: zero-padded to ``pad`` times the samples
    (``pad`` bins per range bin)."""
    return rangefft.range_spectrum(x, "hann", pad, full_scale=full_scale)


def _db(p):
    return 10 * np.log10(np.maximum(p, 1e-30))


def _peak_to_median(power) -> float:
    p = power.reshape(-1, power.shape[-1])
    return float(np.median(_db(p.max(-1)) - _db(np.median(p, -1))))


def peak_to_median_per_chirp(x, samples=None) -> float:
    """Median over chirps and channels of the range profile's peak over its median [dB]."""
    return _peak_to_median(np.abs(range_spectrum(_frame(x, samples))) ** 2)


def coherent_profile(x, samples=None) -> np.ndarray:
    """float [tx, rx, bin]: power [FS^2] of the range spectrum of the loops' mean."""
    return np.abs(range_spectrum(_frame(x, samples).mean(axis=0))) ** 2


def peak_to_median_coherent(x, samples=None) -> float:
    """Peak over median [dB] of the range profile after the loops' coherent sum, median over channels."""
    return _peak_to_median(coherent_profile(x, samples))


def noise_floor_dbfs(x, samples=None) -> float:
    """Thermal noise per range bin [dBFS]: the median bin power of loop-to-loop differences (which cancel
    everything static) halved, i.e. the level a bin of one chirp's profile would have with noise alone.
    Needs at least 2 loops."""
    f = _frame(x, samples)
    if f.shape[0] < 2:
        raise ValueError("noise_floor_dbfs needs at least 2 loops")
    d = (f[1:] - f[:-1]) / np.sqrt(2)
    return float(_db(np.median(np.abs(range_spectrum(d)) ** 2)))


def static_floor_dbfs(x, samples=None) -> float:
    """Median bin power of the coherent (loop-mean) profile [dBFS]: the floor that does not average away."""
    return float(_db(np.median(coherent_profile(x, samples))))


def leakage(x, samples=None, max_bin: int = 6, pad: int = 16) -> tuple[float, float]:
    """TX-to-RX coupling: (level [dBFS], bin) of the strongest tone among bins 1..``max_bin`` (6 bins = 0.24 m
    at the ISK's ~4 cm bins) of the loops' mean, power averaged over channels, found on a ``pad``-times
    zero-padded spectrum: the bin is fractional and the level is the tone's amplitude (no scalloping loss)."""
    p = (np.abs(range_spectrum(_frame(x, samples).mean(axis=0), pad=pad)) ** 2).mean(axis=(0, 1))
    lo = pad // 2                                   # from half a bin: DC itself is not the leakage
    k = lo + int(np.argmax(p[lo:pad * max_bin + 1]))
    return float(_db(p[k])), k / pad


def dc_offset(x, samples=None) -> float:
    """Mean modulus over channels of each channel's complex mean over the frame [counts]."""
    return float(np.abs(_frame(x, samples).mean(axis=(0, 3))).mean())


def image_level_db(x, samples=None) -> float:
    """I/Q image level [dB]: power of the mirror image over the signal, estimated blindly from the frame's
    circularity (standard blind I/Q-imbalance estimation). With y = mu x + nu conj(x) and a proper x
    (tones at integer-ish bins, thermal noise: E[x^2] = 0), rho = |E[y^2]| / E[|y|^2] = 2 r / (1 + r^2)
    with r = |nu / mu|, so r = (1 - sqrt(1 - rho^2)) / rho and the level is 20 log10 r. Each channel's mean
    is removed first (DC is not an image); r is estimated per channel (each TX/RX pair has its own mixer
    path; the estimate's noise bias, mean(|y|^4) / n on |E[y^2]|^2, is taken off) and the level is the mean
    of r^2 over channels. Unlike the power at the mirrored bin of the
    strongest target, it is not limited by the floor under that bin."""
    f = _frame(x, samples)
    f = f - f.mean(axis=(0, 3), keepdims=True)
    n = f.shape[0] * f.shape[3]
    m2 = np.mean(f * f, axis=(0, 3))
    power = np.maximum(np.mean(np.abs(f) ** 2, axis=(0, 3)), 1e-30)
    # |mean(y^2)|^2 of n samples is biased up by about mean(|y|^4) / n (the estimate's own noise): removed
    m2_sq = np.maximum(np.abs(m2) ** 2 - np.mean(np.abs(f) ** 4, axis=(0, 3)) / n, 0.0)
    rho = np.clip(np.sqrt(m2_sq) / power, 1e-15, 1.0)
    r = (1 - np.sqrt(1 - rho * rho)) / rho
    return float(_db(np.mean(r * r)))


def peak_bins(profile, threshold_db: float = 12.0, first_bin: int = 1) -> np.ndarray:
    """int [K]: the bins k >= ``first_bin`` of the positive-frequency half (1..N/2 - 1) of a power
    ``profile`` [N] that are local maxima more than ``threshold_db`` above the profile's median."""
    n = profile.shape[-1]
    h = profile[: n // 2 + 1]
    level = np.median(profile) * 10 ** (threshold_db / 10)
    k = np.arange(1, len(h) - 1)
    mid = h[1:-1]
    return k[(mid > h[:-2]) & (mid >= h[2:]) & (mid > level) & (k >= first_bin)]


def range_peaks(x, samples=None, threshold_db: float = 12.0) -> int:
    """Number of local maxima of the coherent profile (averaged over channels, positive-frequency half,
    bins 1..N/2 - 1) more than ``threshold_db`` above its median (:func:`peak_bins`)."""
    return int(len(peak_bins(coherent_profile(x, samples).mean(axis=(0, 1)), threshold_db)))


def iq_image_ratio_db(gain: float, phase: float) -> float:
    """Image over signal [dB] of an I/Q imbalance where Q is scaled by (1 + gain) and rotated by ``phase``
    [rad] against I: 10 log10((1 + g^2 - 2 g cos phi) / (1 + g^2 + 2 g cos phi)), g = 1 + gain."""
    g = 1.0 + gain
    return float(10 * np.log10((1 + g * g - 2 * g * np.cos(phase)) / (1 + g * g + 2 * g * np.cos(phase))))


def all_stats(x, samples=None, range_bin: float | None = None) -> dict:
    """Every statistic of one frame as a dict (see the functions)."""
    lk, kb = leakage(x, samples)
    out = {"noise_floor_dbfs": noise_floor_dbfs(x, samples), "static_floor_dbfs": static_floor_dbfs(x, samples),
           "peak_median_chirp_db": peak_to_median_per_chirp(x, samples),
           "peak_median_coherent_db": peak_to_median_coherent(x, samples),
           "leakage_dbfs": lk, "leakage_bin": kb, "dc_counts": dc_offset(x, samples),
           "image_db": image_level_db(x, samples), "peaks_over_12db": range_peaks(x, samples)}
    if range_bin:
        out["leakage_m"] = kb * range_bin
    return out

"""The range FFT: the one definition of a chirp's range spectrum (numpy only, so that ``hardware`` uses it too).

For chirps ``x [..., N]`` (complex IF samples, TI sign convention: a target at a positive beat frequency),
window ``w [N]``, zero-padding factor ``pad`` (M = N * pad bins) and full scale ``full_scale``:

    X[k] = sum_n (x[n] - dc) w[n] / (sum(w) full_scale) exp(-j 2 pi k n / M),   k = 0..M-1

with ``dc`` each chirp's mean when ``remove_dc`` (the ADC offset, which leaks into every bin) and 0 otherwise.
Normalised by the window's sum, a complex tone ``A exp(j 2 pi k0 n / N)`` at an integer bin ``k0`` reads
``A / full_scale`` at bin ``k0 * pad``: 1 for a unit tone, dBFS with ``full_scale = 2**15`` (16-bit ADC).
Bin k is at one-way range ``k c fs / (2 S M)`` (:func:`range_axis`).

``centre``: multiply bin k by ``exp(+j 2 pi k (N - 1) / (2 M))``. The sum runs over n = 0..N-1, which puts
the phase ramp ``exp(-j 2 pi k (N - 1) / (2 M))`` across the bins of any tone (the window is symmetric about
n = (N - 1) / 2); centred, every bin of a tone's main lobe has the one phase of the tone at the middle sample,
so that linear interpolation between bins is phase-coherent (backprojection).

The torch version for batches on a device, :func:`millipcd.imaging.range.torch_range_spectrum`, takes its
window and phase from here.
"""

from __future__ import annotations

import numpy as np

from millipcd.radar import C, RadarConfig

WINDOWS = ("hann", "hamming", "blackman", "rect")


def make_window(name: str | None, n: int) -> np.ndarray:
    """float64 [n] window: "hann" (``np.hanning``: symmetric, zero end points), "hamming", "blackman" or
    "rect" ("none" and None also mean rect)."""
    if name in ("rect", "none", None):
        return np.ones(n)
    fn = {"hann": np.hanning, "hamming": np.hamming, "blackman": np.blackman}.get(name)
    if fn is None:
        raise ValueError(f"unknown window {name!r} ({', '.join(WINDOWS)})")
    return fn(n)


def range_window(name: str | None, n: int, full_scale: float = 1.0) -> np.ndarray:
    """float64 [n]: the window ``name`` divided by its sum and by ``full_scale`` (the module's w / (sum(w) fs))."""
    w = make_window(name, n)
    return w / (w.sum() * full_scale)


def centre_phase(n: int, pad: int = 1) -> np.ndarray:
    """complex128 [n * pad]: exp(+j 2 pi k (n - 1) / (2 M)), the factor that centres bin k's phase (see module)."""
    m = n * pad
    return np.exp(1j * 2 * np.pi * np.arange(m) * (n - 1) / (2 * m))


def bin_ranges(m: int, sample_rate: float, slope: float) -> np.ndarray:
    """float64 [m]: one-way range k c fs / (2 S m) of each of ``m`` bins [m], fs in Hz, S in Hz/s."""
    return np.arange(m) * C * sample_rate / (2 * slope * m)


def range_axis(radar: RadarConfig, pad: int = 1) -> np.ndarray:
    """float64 [N*pad]: one-way range of each FFT bin, k * c * fs / (2 S N pad) [m].

    The TI sign convention puts targets at positive beat frequencies, and complex sampling at fs makes
    [0, fs) unambiguous, so every bin is a positive range up to ``radar.max_range``.
    """
    return bin_ranges(radar.num_samples * pad, radar.sample_rate, radar.slope)


def range_spectrum(x, window: str | None = "hann", pad: int = 1, remove_dc: bool = False, centre: bool = False,
                   full_scale: float = 1.0) -> np.ndarray:
    """complex128 [..., N*pad]: the range spectrum X[k] of the module of chirps ``x`` complex [..., N]
    (anything ``np.asarray`` takes), over the last axis, in float64 whatever the input's precision."""
    x = np.asarray(x).astype(np.complex128, copy=False)
    n = x.shape[-1]
    if remove_dc:
        x = x - x.mean(axis=-1, keepdims=True)
    prof = np.fft.fft(x * range_window(window, n, full_scale), n=n * pad, axis=-1)
    return prof * centre_phase(n, pad) if centre else prof

"""Range processing: windowed FFT over the fast-time samples of each chirp."""

from __future__ import annotations

import numpy as np
import torch

from millipcd.radar import C, RadarConfig


def make_window(name: str, n: int) -> np.ndarray:
    """float64 [n] window: "hann" (periodic=False), "hamming", "blackman" or "rect"."""
    if name in ("rect", "none", None):
        return np.ones(n)
    fn = {"hann": np.hanning, "hamming": np.hamming, "blackman": np.blackman}.get(name)
    if fn is None:
        raise ValueError(f"unknown window {name!r} (hann, hamming, blackman, rect)")
    return fn(n)


def range_axis(radar: RadarConfig, pad: int = 1) -> np.ndarray:
    """float64 [N*pad]: one-way range of each FFT bin, k * c * fs / (2 S N pad) [m].

    The TI sign convention puts targets at positive beat frequencies, and complex sampling at fs makes
    [0, fs) unambiguous, so every bin is a positive range up to ``radar.max_range``.
    """
    return _range_axis(radar.num_samples * pad, radar.sample_rate, radar.slope)


def _range_axis(m: int, sample_rate: float, slope: float) -> np.ndarray:
    return np.arange(m) * C * sample_rate / (2 * slope * m)


def range_fft(adc, radar: RadarConfig | None = None, window: str = "hann", pad: int = 1,
              sample_rate: float | None = None, slope: float | None = None, remove_dc: bool = False):
    """Windowed range FFT over the last axis.

    Args:
        adc: complex [..., sample] IF samples (numpy or torch).
        radar: gives fs and S for the range axis (or pass ``sample_rate`` [Hz] and ``slope`` [Hz/s]).
        window: window name (see ``make_window``); normalised so a unit tone peaks at amplitude 1.
        pad: zero-padding factor (FFT length N*pad).
        remove_dc: subtract each chirp's mean first (removes the ADC offset that leaks into every bin).

    Returns:
        (profile complex64 [..., N*pad] (numpy if the input was numpy), ranges float64 [N*pad] [m]).
        ValueError without ``radar`` or both ``sample_rate`` and ``slope`` (there is no range axis then).
    """
    if radar is not None:
        ranges = range_axis(radar, pad)
    elif sample_rate is not None and slope is not None:
        ranges = _range_axis(np.shape(adc)[-1] * pad, sample_rate, slope)
    else:
        raise ValueError("range_fft: give radar, or sample_rate and slope, for the range axis [m]")
    is_numpy = not isinstance(adc, torch.Tensor)
    x = torch.as_tensor(np.asarray(adc) if is_numpy else adc).to(torch.complex64)
    n = x.shape[-1]
    if remove_dc:
        x = x - x.mean(dim=-1, keepdim=True)
    w = make_window(window, n)
    w = torch.as_tensor(w / w.sum(), dtype=torch.float32, device=x.device)
    prof = torch.fft.fft(x * w, n=n * pad, dim=-1)
    return (prof.numpy() if is_numpy else prof), ranges

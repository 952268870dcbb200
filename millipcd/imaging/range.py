"""Range processing: the range FFT of :mod:`millipcd.rangefft` on numpy or torch input, with its range axis.

:func:`torch_range_spectrum` is that definition for batches on a device (same window, normalisation,
padding and phase centring, in the input's precision); :func:`range_fft` takes either.
"""

from __future__ import annotations

import numpy as np
import torch

from millipcd.rangefft import bin_ranges, centre_phase, make_window, range_axis, range_spectrum, range_window

__all__ = ["make_window", "range_axis", "range_fft", "torch_range_spectrum"]


def torch_range_spectrum(x: torch.Tensor, window: str | None = "hann", pad: int = 1, remove_dc: bool = False,
                         centre: bool = False, full_scale: float = 1.0) -> torch.Tensor:
    """:func:`millipcd.rangefft.range_spectrum` of a complex tensor ``x [..., N]``: complex [..., N*pad] in
    ``x``'s precision (complex64 or complex128), on ``x``'s device."""
    n = x.shape[-1]
    real = torch.float64 if x.dtype == torch.complex128 else torch.float32
    if remove_dc:
        x = x - x.mean(dim=-1, keepdim=True)
    w = torch.as_tensor(range_window(window, n, full_scale), dtype=real, device=x.device)
    prof = torch.fft.fft(x * w, n=n * pad, dim=-1)
    if centre:
        prof = prof * torch.as_tensor(centre_phase(n, pad), dtype=prof.dtype, device=x.device)
    return prof


def range_fft(adc, radar=None, window: str = "hann", pad: int = 1, sample_rate: float | None = None,
              slope: float | None = None, remove_dc: bool = False):
    """Windowed range FFT over the last axis (the definition of :mod:`millipcd.rangefft`).

    Args:
        adc: complex [..., sample] IF samples (numpy or torch).
        radar: a ``RadarConfig`` that gives fs and S for the range axis (or pass ``sample_rate`` [Hz] and
            ``slope`` [Hz/s]).
        window: window name (see ``make_window``); normalised so a unit tone peaks at amplitude 1.
        pad: zero-padding factor (FFT length N*pad).
        remove_dc: subtract each chirp's mean first (removes the ADC offset that leaks into every bin).

    Returns:
        (profile complex64 [..., N*pad] (numpy, computed in float64, if the input was numpy; a tensor on the
        input's device otherwise), ranges float64 [N*pad] [m]).
        ValueError without ``radar`` or both ``sample_rate`` and ``slope`` (there is no range axis then).
    """
    if radar is not None:
        ranges = range_axis(radar, pad)
    elif sample_rate is not None and slope is not None:
        ranges = bin_ranges(np.shape(adc)[-1] * pad, sample_rate, slope)
    else:
        raise ValueError("range_fft: give radar, or sample_rate and slope, for the range axis [m]")
    if isinstance(adc, torch.Tensor):
        return torch_range_spectrum(adc.to(torch.complex64), window, pad, remove_dc), ranges
    return range_spectrum(adc, window, pad, remove_dc).astype(np.complex64), ranges

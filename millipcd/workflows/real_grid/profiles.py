"""Range profiles of one grid position and their strongest peaks."""

from __future__ import annotations

import numpy as np


def range_profile(adc_frame, radar) -> tuple[np.ndarray, np.ndarray]:
    """(ranges float64 [N] [m], magnitude float64 [N]): the Hann range FFT (``millipcd.rangefft``, a unit
    tone reads 1) of one frame complex [loop, tx, rx, sample], magnitude averaged over loops, TX and RX."""
    from millipcd.rangefft import range_axis, range_spectrum

    x = np.asarray(adc_frame).reshape(-1, radar.num_samples)
    return range_axis(radar), np.abs(range_spectrum(x, "hann")).mean(0)


def profile_peaks(ranges, mag, n: int = 6, min_separation: int = 2) -> list[dict]:
    """The ``n`` strongest local maxima of a range profile beyond 0.3 m: range [m] and dB over the median."""
    med = np.median(mag)
    order = np.argsort(mag)[::-1]
    out: list[int] = []
    for i in order:
        if ranges[i] < 0.3 or not (0 < i < len(mag) - 1) or mag[i] < mag[i - 1] or mag[i] < mag[i + 1]:
            continue
        if all(abs(i - j) > min_separation for j in out):
            out.append(int(i))
        if len(out) == n:
            break
    return [{"range_m": round(float(ranges[i]), 3), "db_over_median": round(float(20 * np.log10(mag[i] / med)), 1)}
            for i in out]

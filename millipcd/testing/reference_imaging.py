"""A straightforward NumPy transcription of the paper's Algorithm 1, frame by frame.

It recomputes every voxel-antenna distance and interpolates every range profile for every frame, as the
algorithm is written. It is the correctness reference for ``Backprojector`` (tests) and the baseline of
``benchmarks/bench_imaging.py``; use ``Backprojector`` for real work.
"""

from __future__ import annotations

import numpy as np

from millipcd.imaging.backprojection import array_taper
from millipcd.imaging.grid import ImagingConfig, PolarGrid
from millipcd.radar import RadarConfig
from millipcd.rangefft import range_axis, range_spectrum


def backproject_reference(adc_frame, radar: RadarConfig, config: ImagingConfig | None = None) -> np.ndarray:
    """Complex image [Nr, Na, Ne] of one frame, adc_frame complex [loop, tx, rx, sample]."""
    cfg = config or ImagingConfig()
    grid = PolarGrid.from_config(radar, cfg)
    x = adc_frame.mean(axis=0) if cfg.loops == "mean" else adc_frame[0]          # [T, R, N]
    prof = range_spectrum(x, cfg.window, cfg.pad, centre=True)
    ranges = range_axis(radar, cfg.pad)
    voxels = grid.points().reshape(-1, 3)
    image = np.zeros(len(voxels), dtype=np.complex128)
    taper = array_taper(radar, cfg.array_taper)
    for i, tx_index in enumerate(radar.tx_order):
        tx = radar.tx_positions[tx_index]
        for j, rx in enumerate(radar.rx_positions):
            d = (np.linalg.norm(voxels - tx, axis=1) + np.linalg.norm(voxels - rx, axis=1)) / 2
            s = np.interp(d, ranges, prof[i, j].real) + 1j * np.interp(d, ranges, prof[i, j].imag)
            if cfg.amplitude == "paper":
                amp = 1 / (4 * np.pi * d ** 2)
            elif cfg.amplitude == "compensated":
                amp = d ** 2
            else:
                amp = 1.0
            image += s * amp * np.exp(-1j * 4 * np.pi * d / radar.wavelength) * taper[i * radar.num_rx + j]
    return image.reshape(grid.shape)

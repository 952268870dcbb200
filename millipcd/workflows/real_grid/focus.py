"""How the grid's steps were established: the chair's coherent focus for trial steps."""

from __future__ import annotations

import numpy as np


def focus_scan(capture, axis: str, factors, unit: float | None = None) -> list[dict]:
    """Focus of the chair for trial grid steps: for each factor k, the grid is re-posed with step k * unit
    along ``axis`` ("v": vertical, stop 2's 64 positions only; "h": horizontal, all stops, every 4th
    vertical position) and imaged on a fine grid around the chair (1.72-1.84 m); returns the peak magnitude
    (the coherent gain: largest when the assumed positions match the true ones) and where it lies.
    ``unit`` defaults to lambda/2 at 62 GHz. Reads the capture's provenance for the grid's shape and the
    other step."""
    from hardware.grid import HALF_WAVELENGTH_62GHZ, grid_poses
    from millipcd.capture import Capture
    from millipcd.imaging.aperture import image_aperture
    from millipcd.imaging.grid import PolarGrid

    unit = HALF_WAVELENGTH_62GHZ if unit is None else unit
    with Capture(capture) as cap:
        grid = cap.provenance["grid"]
        n_h, n_s = grid["stops"], grid["positions_per_stop"]
        adc, radar = cap.adc[:], cap.radar
    idx = np.arange(n_h * n_s).reshape(n_h, n_s)
    ranges = np.arange(1.72, 1.841, 0.01)
    if axis == "v":
        sel = idx[n_h // 2]
        g = PolarGrid(ranges, np.radians(np.arange(-8, 4.1, 1.0)), np.radians(np.arange(-20, 2.1, 0.25)))
    elif axis == "h":
        sel = idx[:, ::4].reshape(-1)
        g = PolarGrid(ranges, np.radians(np.arange(-20, 16.1, 0.5)), np.radians(np.arange(-12, -5.9, 1.0)))
    else:
        raise ValueError(f"axis must be 'v' or 'h' (got {axis!r})")
    out = []
    for k in factors:
        step_h, step_v = (grid["step_h_m"], k * unit) if axis == "v" else (k * unit, grid["step_v_m"])
        poses = grid_poses(n_h, n_s, step_h, step_v).reshape(-1, 4, 4)
        im = image_aperture(adc[sel], poses[sel], radar, grid=g)
        i = np.unravel_index(int(im.magnitude.argmax()), im.magnitude.shape)
        out.append({"factor": float(k), "step_m": float(k * unit), "peak": round(float(im.magnitude.max()), 2),
                    "range_m": round(float(g.ranges[i[0]]), 3),
                    "azimuth_deg": round(float(np.degrees(g.azimuths[i[1]])), 2),
                    "elevation_deg": round(float(np.degrees(g.elevations[i[2]])), 2)})
    return out

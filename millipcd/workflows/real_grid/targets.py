"""Where the chair and the wall are: the radar image's strongest voxel in each target's range window, and the
depth image's span of the chair."""

from __future__ import annotations

import numpy as np

from millipcd.workflows.real_grid.depth import depth_image

# range windows [m] around the peaks at 1.80 and 3.16 m (docs/real_grid_scan.md)
TARGETS = {"chair": (1.6, 2.0), "wall": (2.9, 3.4)}


def target_places(image, windows=TARGETS) -> dict:
    """Strongest voxel of an ApertureImage in each range window: range [m], azimuth and elevation [deg]."""
    g = image.grid
    out = {}
    for name, (lo, hi) in windows.items():
        sel = (g.ranges >= lo) & (g.ranges <= hi)
        sub = image.magnitude[sel]
        i, a, e = np.unravel_index(int(sub.argmax()), sub.shape)
        out[name] = {"range_m": round(float(g.ranges[sel][i]), 3),
                     "azimuth_deg": round(float(np.degrees(g.azimuths[a])), 1),
                     "elevation_deg": round(float(np.degrees(g.elevations[e])), 1)}
    return out


def depth_angles(recording, windows=None) -> dict:
    """Where the depth image puts the chair: the azimuth/elevation span [deg] of its pixels between 1.4 and
    1.75 m of depth in the image's centre columns (the chair is the only object at that depth there)."""
    from hardware.depthcam import ZED_MINI_720P_FOCAL_PX

    d = depth_image(recording)
    h, w = d.shape
    v, u = np.mgrid[0:h, 0:w]
    f = ZED_MINI_720P_FOCAL_PX
    sel = (d >= 1.4) & (d <= 1.75) & (u > 0.3 * w) & (u < 0.7 * w) & (v < 0.75 * h)
    az = np.degrees(np.arctan(-(u[sel] - (w - 1) / 2) / f))
    el = np.degrees(np.arctan(-(v[sel] - (h - 1) / 2) / f))
    return {"chair": {"azimuth_deg": [round(float(np.percentile(az, 5)), 1), round(float(np.percentile(az, 95)), 1)],
                      "elevation_deg": [round(float(np.percentile(el, 5)), 1), round(float(np.percentile(el, 95)), 1)],
                      "depth_m": round(float(np.median(d[sel])), 3)}}

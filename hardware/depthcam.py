"""A depth camera's image -> points in the radar frame (ground truth for a real scan).

Pinhole model: pixel (u, v) (column, row, 0-based, pixel centres at integers) with depth D along the
optical axis (a ZED reports this Z-depth, not the distance along the ray) lies at
``x_cam = (u - cx) D / f``, ``y_cam = (v - cy) D / f``, ``z_cam = D`` in the camera's optical frame
(x right, y down, z forward). The radar frame (docs/ARCHITECTURE.md: +x boresight, +y left, +z up) of a camera looking
along the radar's boresight has ``x = z_cam``, ``y = -x_cam``, ``z = -y_cam`` (``OPTICAL_TO_RADAR``); the
camera-to-radar offset ``t`` [m] (where the camera's centre sits in the radar frame) is then added:
``p_radar = OPTICAL_TO_RADAR @ p_cam + t``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from millipcd.radar import in_field_of_view

# columns: the optical axes (x right, y down, z forward) in radar axes (+x forward, +y left, +z up)
OPTICAL_TO_RADAR = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


@dataclass(frozen=True)
class Pinhole:
    """Pinhole intrinsics [px]: focal length ``f`` and principal point (``cx``, ``cy``); image size [px]."""

    f: float
    cx: float
    cy: float
    width: int
    height: int

    @classmethod
    def centred(cls, f: float, width: int, height: int) -> "Pinhole":
        """Principal point at the image centre ((width - 1) / 2, (height - 1) / 2)."""
        return cls(float(f), (width - 1) / 2, (height - 1) / 2, int(width), int(height))


ZED_MINI_720P_FOCAL_PX = 700.0   # the authors' value (proc_depimg_1210.m) for the ZED Mini's left camera at 720p


def read_depth_mat(path, key: str = "depimg", scale: float = 1e-3) -> np.ndarray:
    """float32 [H, W] depth [m] from a MATLAB .mat (variable ``key``, millimetres by default: ``scale``
    converts to metres); 0, negative and NaN become NaN (no depth)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such depth file")
    try:
        import scipy.io

        doc = scipy.io.loadmat(path)
    except Exception as e:  # scipy raises several kinds for a bad file
        raise ValueError(f"{path}: not a readable MATLAB file ({e})") from None
    if key not in doc:
        raise ValueError(f"{path}: no variable {key!r} (has {', '.join(k for k in doc if not k.startswith('__'))})")
    d = np.asarray(doc[key], dtype=np.float32)
    if d.ndim != 2:
        raise ValueError(f"{path}: {key} has shape {d.shape}, expected [rows, columns]")
    d = d * np.float32(scale)
    d[~np.isfinite(d) | (d <= 0)] = np.nan
    return d


def depth_to_points(depth, camera: Pinhole, offset=(0.0, 0.0, 0.0), stride: int = 1,
                    min_depth: float = 0.1, max_depth: float = 15.0) -> np.ndarray:
    """float64 [M, 3] points in the radar frame [m] from ``depth`` float [H, W] (Z-depth [m], NaN = none).

    ``offset``: the camera centre in the radar frame [m]; ``stride``: every stride-th row and column;
    depths outside [min_depth, max_depth] (the ZED Mini's 0.1-15 m) are dropped."""
    d = np.asarray(depth, dtype=np.float64)
    if d.shape != (camera.height, camera.width):
        raise ValueError(f"depth image {d.shape} does not match the camera's {camera.height} x {camera.width}")
    v, u = np.mgrid[0:d.shape[0]:stride, 0:d.shape[1]:stride]
    z = d[::stride, ::stride]
    ok = np.isfinite(z) & (z >= min_depth) & (z <= max_depth)
    u, v, z = u[ok], v[ok], z[ok]
    cam = np.stack([(u - camera.cx) * z / camera.f, (v - camera.cy) * z / camera.f, z], axis=1)
    return cam @ OPTICAL_TO_RADAR.T + np.asarray(offset, dtype=np.float64)


def crop_to_view(points, fov_deg=(60.0, 30.0), r_min: float = 0.0, r_max: float = 10.0) -> np.ndarray:
    """bool [M]: points [M, 3] (radar frame) with |azimuth| <= fov_deg[0], |elevation| <= fov_deg[1] and
    range in [r_min, r_max] [m]: :func:`millipcd.radar.in_field_of_view` (the project's one field-of-view
    test) of a radar at the origin, in front of it (x > 0), and the near bound r_min."""
    p = np.asarray(points, dtype=np.float64)
    inside = in_field_of_view(p, np.eye(4), fov_deg, r_max)
    return inside & (np.einsum("ij,ij->i", p, p) >= r_min * r_min) & (p[:, 0] > 0)

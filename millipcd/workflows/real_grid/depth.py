"""The depth camera's ground truth: the recording's ZED Mini depth image as points in the radar's axes,
cropped to the radar's view and thinned to one point per voxel."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from millipcd.workflows.real_grid.recording import DEPTH_FILE, FOV_DEG, R_MAX, R_MIN


def depth_image(recording) -> np.ndarray:
    """float32 [H, W] the recording's depth image [m] (720 x 1280; NaN: no valid depth)."""
    from hardware.depthcam import read_depth_mat

    return read_depth_mat(Path(recording) / DEPTH_FILE)


def depth_points(recording, stride: int = 2):
    """float64 [M, 3] the ZED depth image as points in radar axes with a zero offset (camera at the array
    centre), and the Pinhole used (f = 700 px, principal point at the image centre)."""
    from hardware.depthcam import ZED_MINI_720P_FOCAL_PX, Pinhole, depth_to_points

    depth = depth_image(recording)
    cam = Pinhole.centred(ZED_MINI_720P_FOCAL_PX, depth.shape[1], depth.shape[0])
    return depth_to_points(depth, cam, stride=stride), cam


def crop(points, fov=FOV_DEG, r_min: float = R_MIN, r_max: float = R_MAX) -> np.ndarray:
    """The points [M, 3] (radar frame) inside the field of view and range."""
    from hardware.depthcam import crop_to_view

    p = np.asarray(points)
    return p[crop_to_view(p, fov, r_min, r_max)]


def voxel_downsample(points, voxel: float = 0.02) -> np.ndarray:
    """One point (the first) per ``voxel`` [m] cube."""
    from millipcd.pointcloud import voxel_first

    p = np.asarray(points)
    return p[voxel_first(p, voxel)]

"""The real grid scan end to end (``millipcd hw grid-scan``, ``examples/real_grid_scan.sh``).

Input: a capture made by ``millipcd hw import-grid`` of ``iwr6843isk_sar_grid_zhuoming34`` (the IWR6843ISK
moved to 3 x 64 positions in front of an office scene) and that recording's ZED Mini depth image
(``recording``: where it lies, the view shared by radar and camera, the imaging grid, the capture check).
Stages (``run.run_grid_scan``), everything in the radar frame of the array centre (+x boresight, +y left,
+z up), which is the capture's world frame:

1. the backprojection over all positions (``millipcd.imaging.aperture``): one coherent image, its
   detections = the coarse cloud; the centre position's range profile (``profiles``);
2. the depth image as points (``depth``, ``hardware.depthcam``), moved by a camera-to-radar offset estimated by
   registering the coarse cloud to it (``registration``: a bounded grid search), cropped to the radar's
   field of view and range;
3. the shipped network on the capture (``millipcd.reconstruct.reconstruct_capture``, the demo's path);
4. the same scene built from boxes (``scenes.builtin("grid_scan_office")``) simulated along the same grid
   with the same radar profile (``simulate``) and imaged the same way;
5. metrics (``millipcd.metrics.cloud_metrics`` without EMD: P/R/F at 0.1/0.2/0.3 m, L1-ChD; the chair's and
   wall's places, ``targets``) and ``compare.png`` (``figure``).

``focus`` holds how the grid's steps were established. Every public name is importable from this package.
"""

from millipcd.workflows.real_grid.depth import crop, depth_image, depth_points, voxel_downsample
from millipcd.workflows.real_grid.figure import compare_figure
from millipcd.workflows.real_grid.focus import focus_scan
from millipcd.workflows.real_grid.profiles import profile_peaks, range_profile
from millipcd.workflows.real_grid.recording import (COARSE_DYNAMIC_RANGE_DB, DEPTH_FILE, FOV_DEG, R_MAX, R_MIN,
                                                    RECORDING_NAME, aperture_config, check_grid_capture,
                                                    default_recording)
from millipcd.workflows.real_grid.registration import (MIN_REGISTRATION_GAIN, OFFSET_BOUNDS, choose_offset,
                                                       register_offset, registered_depth)
from millipcd.workflows.real_grid.run import network_capture, run_grid_scan
from millipcd.workflows.real_grid.simulate import simulate_grid
from millipcd.workflows.real_grid.targets import TARGETS, depth_angles, target_places

__all__ = ["COARSE_DYNAMIC_RANGE_DB", "DEPTH_FILE", "FOV_DEG", "MIN_REGISTRATION_GAIN", "OFFSET_BOUNDS",
           "RECORDING_NAME", "R_MAX", "R_MIN", "TARGETS", "aperture_config", "check_grid_capture", "choose_offset",
           "compare_figure", "crop", "default_recording", "depth_angles", "depth_image", "depth_points", "focus_scan",
           "network_capture", "profile_peaks", "range_profile", "register_offset", "registered_depth", "run_grid_scan", "simulate_grid",
           "target_places", "voxel_downsample"]

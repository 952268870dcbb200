"""benchmarks/real_grid_errors.py: the sorting of false points against the depth camera's surfaces, on a
hand-made scene with known answers."""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))


def _wall_and_floor():
    """A wall at x = 2 m (|y| <= 1.5, z from -0.8 to 1 m) and a floor at z = -0.8 m from x = 1.8 to 2 m, as
    a depth camera at the origin would see them, every 1 cm."""
    y, z = np.meshgrid(np.arange(-1.5, 1.5, 0.01), np.arange(-0.8, 1.0, 0.01))
    wall = np.stack([np.full(y.size, 2.0), y.ravel(), z.ravel()], 1)
    x, y = np.meshgrid(np.arange(1.8, 2.0, 0.01), np.arange(-0.8, 0.8, 0.01))
    floor = np.stack([x.ravel(), y.ravel(), np.full(x.size, -0.8)], 1)
    return np.concatenate([wall, floor])


def test_false_points_are_sorted_by_where_they_lie_against_the_camera_surface():
    from real_grid_errors import DepthView

    view = DepthView(_wall_and_floor())
    assert abs(view.floor_z - (-0.8)) < 1e-9
    points = np.array([[2.0, 0.0, 0.0],       # on the wall: true
                       [2.05, 0.3, 0.2],      # 5 cm behind it: true (within 0.2 m)
                       [3.0, 0.0, 0.0],       # 1 m behind it
                       [3.5, 0.1, 0.1],       # 1.5 m behind it
                       [1.0, 0.0, 0.0],       # 1 m in front of it, in free space
                       [3.0, 0.0, -0.95],     # behind the wall (1.05 m) and 0.15 m below the floor
                       [2.6, 1.85, 0.0],      # azimuth 35.4 deg: behind the wall (0.73 m), at the edge of the view
                       [1.6, -1.3, 0.0]])     # azimuth -39 deg: beyond the wall's end, where the camera saw nothing
    w = view.classify(points)
    assert w["points"] == 8 and w["false"] == 6
    assert w["false_behind_surface"] == 4 and w["false_in_front"] == 1 and w["false_no_depth_that_way"] == 1
    assert w["false_below_floor"] == 1 and w["false_at_edge"] == 2
    assert 0.9 < w["behind_by_m_quartiles"][1] < 1.1     # the median of 0.73, 1.0, 1.05 and 1.5 m, per 1 deg cell
    by_range = {(lo, hi): (n, p) for lo, hi, n, p in w["by_range"]}
    assert by_range[(0.5, 1.5)] == (1, 0.0) and by_range[(2.0, 2.5)] == (3, 0.67)
    recall = view.recall_by_region(points)
    assert recall["floor (lowest 10 cm)"][1] == 0.0

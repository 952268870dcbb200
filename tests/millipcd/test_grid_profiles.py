"""benchmarks/grid_profiles.py --where: where a double trip and a wall's mirror image a target."""

import numpy as np
import pytest

from tests.conftest import load_script


@pytest.fixture(scope="module")
def bench():
    return load_script("benchmarks/grid_profiles.py")


def _grid_poses(radar, stops=3, heights=16):
    """The grid recording's aperture, smaller: stops 4 lambda apart in y, positions lambda/2 apart in z."""
    y, z = np.meshgrid((np.arange(stops) - (stops - 1) / 2) * 4 * radar.wavelength,
                       (np.arange(heights) - (heights - 1) / 2) * radar.wavelength / 2, indexing="ij")
    poses = np.tile(np.eye(4), (y.size, 1, 1))
    poses[:, 1, 3], poses[:, 2, 3] = y.ravel(), z.ravel()
    return poses


def test_a_double_trip_images_at_twice_the_range_with_the_sines_doubled(bench):
    """A double trip's path is twice the direct one at every channel, so its IF samples are the direct
    ones' phase doubled (beat frequency and phase): squaring a point target's unit-amplitude samples makes
    one. Its image peaks at 2 r, asin(2 sin az), asin(2 sin el), and double_trip_source maps that back."""
    from hardware.grid import GRID_DEFAULTS
    from hardware.ticfg import load_setup
    from millipcd.testing.synthetic import point_target_adc

    radar = load_setup(GRID_DEFAULTS["config"]).radar
    poses = _grid_poses(radar)
    src = np.array([2.0, 10.0, 5.0])                                  # r [m], az, el [deg]
    direct = point_target_adc(radar, bench.to_xyz(src)[None], poses, spreading=False)
    double = (direct / np.abs(direct)) ** 2
    r = np.arange(3.6, 4.4, float(radar.range_resolution))
    az, el = np.arange(10.0, 31.0, 1.0), np.arange(0.0, 21.0, 1.0)
    p = bench.image_rae(double, poses, radar, r, az, el)
    i, j, k = np.unravel_index(np.argmax(p), p.shape)
    assert r[i] == pytest.approx(4.0, abs=radar.range_resolution)
    assert az[j] == pytest.approx(np.degrees(np.arcsin(2 * np.sin(np.radians(10.0)))), abs=1.0)   # 20.3 deg
    assert el[k] == pytest.approx(10.0, abs=1.0)                                                  # 10.0 deg
    back = bench.double_trip_source(np.array([r[i], az[j], el[k]]))
    assert back[0] == pytest.approx(src[0], abs=radar.range_resolution)
    assert back[1:] == pytest.approx(src[1:], abs=0.6)


def test_a_wall_mirror_maps_the_image_back_to_its_target(bench):
    target = np.array([1.2, -1.5, -0.1])                              # radar frame [m]
    wall = 3.2
    image = target.copy()
    image[0] = 2 * wall - target[0]                                   # 5.2 m ahead, beyond the wall
    back = bench.mirror_source(bench.to_rae(image), wall)
    assert bench.to_xyz(back) == pytest.approx(target, abs=1e-9)
    assert bench.to_rae(image)[0] > wall > bench.to_rae(target)[0]


def test_wall_range_in_a_square_room(bench):
    square = np.array([[-2.0, -2.0], [2.0, -2.0], [2.0, 2.0], [-2.0, 2.0]])
    d = bench.wall_range(square, (0.0, 0.0, 0.65), np.array([0.0, 45.0, 90.0, -135.0]))
    assert d == pytest.approx([2.0, 2.0 * np.sqrt(2), 2.0, 2.0 * np.sqrt(2)])
    assert bench.wall_range(square, (1.0, 0.0), np.array([0.0, 180.0])) == pytest.approx([1.0, 3.0])

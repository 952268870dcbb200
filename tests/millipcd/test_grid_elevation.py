"""benchmarks/grid_elevation.py: where a vertical lambda/2 synthetic aperture images a direction."""

import numpy as np
import pytest

from tests.conftest import load_script


@pytest.fixture(scope="module")
def bench():
    return load_script("benchmarks/grid_elevation.py")


def test_the_floor_images_at_its_own_elevation_down_to_minus_30_deg_and_at_its_alias_below(bench):
    h = 0.65
    r = np.array([h / np.sin(np.radians(20.0)), h / np.sin(np.radians(40.0)), h / 1.0, 0.5])
    el = bench.floor_image_deg(r, h)
    assert el[0] == pytest.approx(-20.0)
    assert el[1] == pytest.approx(np.degrees(np.arcsin(1 - np.sin(np.radians(40.0)))))   # 20.9 deg
    assert el[2] == pytest.approx(0.0, abs=1e-9)                                          # straight down
    assert np.isnan(el[3])                                                                # the floor is further


def test_a_reflector_40_deg_below_images_at_its_alias_on_the_grids_vertical_aperture(bench):
    """64 positions lambda/2 apart vertically (the grid recording's stop): the two-way phase steps
    2 pi sin(el), so a reflector at -40 deg peaks at asin(1 - sin 40 deg) = +20.9 deg, and one at -15 deg
    where it is."""
    from hardware.grid import GRID_DEFAULTS
    from hardware.ticfg import load_setup
    from millipcd.testing.synthetic import point_target_adc

    radar = load_setup(GRID_DEFAULTS["config"]).radar
    poses = np.tile(np.eye(4), (64, 1, 1))
    poses[:, 2, 3] = (np.arange(64) - 31.5) * radar.wavelength / 2
    r = np.arange(1.0, 2.0, float(radar.range_resolution))
    for el_deg, expected in ((-40.0, bench.floor_image_deg([1.0], np.sin(np.radians(40.0)))[0]), (-15.0, -15.0)):
        e = np.radians(el_deg)
        target = 1.5 * np.array([[np.cos(e), 0.0, np.sin(e)]])
        p_db, el = bench.image_db(point_target_adc(radar, target, poses), poses, radar, r)
        i, j = np.unravel_index(np.argmax(p_db), p_db.shape)
        assert r[i] == pytest.approx(1.5, abs=radar.range_resolution)
        assert el[j] == pytest.approx(expected, abs=1.0)

"""The real grid scan end to end (examples/real_grid_scan.sh on a reduced grid), the depth camera's points,
and fine-tuning on the real capture. The recording is read from ../shared (the ``grid_dir``
fixture in tests/conftest.py): a missing one skips the tests with a message, and fails them under CI=true
(tests/ci.py)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hardware.depthcam import OPTICAL_TO_RADAR, Pinhole, crop_to_view, depth_to_points, read_depth_mat
from millipcd.metrics import precision_recall_f

REPO = Path(__file__).resolve().parents[2]


def _millipcd_env():
    env = dict(os.environ)
    exe = Path(sys.executable).parent / "millipcd"
    if exe.exists():
        env["MILLIPCD"] = str(exe)
    return env


@pytest.fixture(scope="module")
def example_out(grid_dir, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("real_grid") / "out"
    r = subprocess.run(["bash", str(REPO / "examples" / "real_grid_scan.sh"), str(out), "3x8"], cwd=REPO,
                       env=_millipcd_env(), capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    return out


def test_depth_to_points_against_a_hand_computed_pixel():
    cam = Pinhole.centred(700.0, 1280, 720)
    assert (cam.cx, cam.cy) == (639.5, 359.5)
    d = np.full((720, 1280), np.nan, np.float32)
    d[100, 1000] = 2.0                       # row 100, column 1000, 2 m along the optical axis
    p = depth_to_points(d, cam, offset=(0.01, -0.02, 0.03))
    # x_cam = (1000 - 639.5) * 2 / 700 = 1.03 (right), y_cam = (100 - 359.5) * 2 / 700 = -0.741429 (up)
    # radar: x = z_cam + 0.01, y = -x_cam - 0.02, z = -y_cam + 0.03
    np.testing.assert_allclose(p, [[2.01, -1.05, 0.771428571]], atol=1e-6)
    np.testing.assert_array_equal(OPTICAL_TO_RADAR @ [0, 0, 1], [1, 0, 0])


def test_depth_file_reads_in_metres(grid_dir):
    d = read_depth_mat(grid_dir / "depth" / "depth000001.mat")
    assert d.shape == (720, 1280) and d.dtype == np.float32
    assert np.nanmedian(d) == pytest.approx(1.944, abs=0.01)    # README: median 1.94 m
    import scipy.io

    raw = scipy.io.loadmat(grid_dir / "depth" / "depth000001.mat")["depimg"]
    p = depth_to_points(d, Pinhole.centred(700.0, 1280, 720))
    v, u = 360, 640                           # the pixel right of and below the image centre
    want = [raw[v, u] / 1000, -(u - 639.5) * raw[v, u] / 1000 / 700, -(v - 359.5) * raw[v, u] / 1000 / 700]
    assert np.min(np.linalg.norm(p - want, axis=1)) < 1e-6
    with pytest.raises(ValueError, match="no variable 'nope'"):
        read_depth_mat(grid_dir / "depth" / "depth000001.mat", key="nope")


def test_crop_to_view():
    pts = np.array([[1.0, 0, 0], [1.0, 1.0, 0], [1.0, 0, 0.7], [-1.0, 0, 0], [6.0, 0, 0]])
    np.testing.assert_array_equal(crop_to_view(pts, (40, 30), 0.5, 5.0), [True, False, False, False, False])


def test_crop_to_view_agrees_with_the_radar_field_of_view():
    """crop_to_view (radar frame, near bound r_min) is millipcd.radar.in_field_of_view of a radar at the
    origin: the same points, and the same as azimuth and elevation from atan2 and arcsin (off the boundaries)."""
    from millipcd.radar import in_field_of_view

    rng = np.random.default_rng(5)
    pts = rng.uniform(-6, 6, (20000, 3))
    for fov, r_min, r_max in (((60.0, 30.0), 0.0, 10.0), ((40.0, 25.0), 0.5, 4.0), ((89.0, 80.0), 1.0, 8.0)):
        got = crop_to_view(pts, fov, r_min, r_max)
        r = np.linalg.norm(pts, axis=1)
        np.testing.assert_array_equal(got, in_field_of_view(pts, np.eye(4), fov, r_max) & (r >= r_min))
        az = np.degrees(np.arctan2(pts[:, 1], pts[:, 0]))
        el = np.degrees(np.arcsin(pts[:, 2] / r))
        trig = (pts[:, 0] > 0) & (np.abs(az) <= fov[0]) & (np.abs(el) <= fov[1]) & (r >= r_min) & (r <= r_max)
        np.testing.assert_array_equal(got, trig)
        assert 0 < got.sum() < len(pts)


def test_precision_recall_f_known_answer():
    gt = np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]])
    pred = np.array([[0.05, 0, 0], [1.5, 0, 0]])
    p, r, f = precision_recall_f(pred, gt, 0.1)
    assert (p, r) == (0.5, 0.25) and f == pytest.approx(2 * 0.5 * 0.25 / 0.75)
    assert precision_recall_f(np.zeros((0, 3)), gt, 0.1) == (0.0, 0.0, 0.0)


def test_example_script_on_a_reduced_grid(example_out):
    for name in ("scan.capture.h5", "coarse.ply", "dense.ply", "depth.ply", "sim.capture.h5", "compare.png",
                 "metrics.json"):
        assert (example_out / name).is_file(), name
    m = json.loads((example_out / "metrics.json").read_text())
    assert m["frames"] == 24
    # TX1/TX3 only: the network's input is imaged from pairs of vertically adjacent positions (3 x 8 -> 12 frames)
    assert m["network"]["stacked_rows"] == 2 and m["network"]["patch_poses"] == 12
    for key in ("coarse", "dense"):
        for field in ("l1_chamfer", "precision_0.2", "recall_0.2", "f_0.2"):
            assert np.isfinite(m[key][field]), (key, field)
        assert 0 <= m[key]["f_0.2"] <= 1 and m[key]["points"] > 0
    bin_m = m["range_bin_m"]
    assert abs(m["range_profile_peaks"][0]["range_m"] - 1.80) <= bin_m      # the chair, docs/real_grid_scan.md's 1.80 m
    assert abs(m["targets"]["chair"]["range_m"] - 1.80) <= bin_m
    assert abs(m["targets"]["wall"]["range_m"] - 3.16) <= bin_m
    chair, seen = m["targets"]["chair"], m["depth_targets"]["chair"]
    assert seen["azimuth_deg"][0] <= chair["azimuth_deg"] <= seen["azimuth_deg"][1]
    assert seen["elevation_deg"][0] <= chair["elevation_deg"] <= seen["elevation_deg"][1]
    assert all(abs(v) <= 0.05 for v in m["camera_offset_m"])
    from millipcd.ply import read_ply

    depth, _ = read_ply(example_out / "depth.ply")
    assert crop_to_view(depth, (40.0, 25.0), 0.5, 4.0).all() and len(depth) > 1000
    assert m["sim"]["points"] > 0
    from millipcd.capture import Capture

    with Capture(example_out / "sim.capture.h5") as sim:
        # thermal noise at the recording's 2.047 Msps: 4.97 counts at 4 Msps scaled by sqrt(fs) (sim.receiver)
        assert sim.provenance["adc_noise_rms"] == pytest.approx(4.97 * np.sqrt(2.047e6 / 4e6), rel=1e-6)
        # the training simulator's path set (world-fixed diffuse, hidden scatter, through-wall returns)
        cfg = sim.provenance["config"]
        assert (cfg["diffuse"], cfg["hidden"], cfg["through_wall"], cfg["paths"]) == ("fixed", True, True, "all")


def test_fine_tuning_path_on_the_real_capture(example_out, grid_dir, tmp_path):
    """dataset from-captures on the real capture (depth cloud as ground truth) and train --init from the
    shipped weights run end to end. One scene is not a training set: this checks the path, not a result."""
    from millipcd.cli.main import main
    from millipcd.weights import default_checkpoint

    cap = tmp_path / "real.capture.h5"
    assert main(["hw", "import-grid", str(grid_dir / "sardata"), "-o", str(cap), "--positions", "3x8",
                 "--cloud", str(example_out / "depth.ply")]) == 0
    data = tmp_path / "data"
    # the shipped weights take 2048 coarse points within 5 m and 4096 ground-truth points per patch
    assert main(["dataset", "from-captures", str(cap), "-o", str(data), "--poses", "8", "--min-input-points", "16",
                 "--input-points", "2048", "--output-points", "4096", "--input-max-range", "5"]) == 0
    manifest = json.loads((data / "dataset.json").read_text())
    assert len(manifest["patches"]) == 3
    run = tmp_path / "run"
    assert main(["train", "--data", str(data), "-o", str(run), "--init", str(default_checkpoint()), "--epochs", "1",
                 "--batch-size", "2", "--quiet"]) == 0
    assert (run / "last.pt").is_file()

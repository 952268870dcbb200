"""``millipcd view --rrd``: the recording read back holds the capture's poses, per-frame coarse points and range
profiles on the frame timeline, its ground truth and the clouds given, exactly as logged."""

import numpy as np
import pytest

from millipcd.capture import Capture
from millipcd.cli.main import main
from millipcd.imaging.pipeline import image_capture
from millipcd.pointcloud import PointCloud
from millipcd.radar import IWR6843ISK
from millipcd.testing.synthetic import look_at, write_point_target_capture

rr = pytest.importorskip("rerun", reason="rerun-sdk (millipcd[rerun]) is not installed")

RADAR = IWR6843ISK.replace(num_loops=2)
TARGETS = np.array([[3.0, 0.4, 1.2], [4.2, -0.6, 1.0]])


@pytest.fixture(scope="module")
def scan(tmp_path_factory):
    d = tmp_path_factory.mktemp("rrd")
    T = np.stack([look_at((0.5 + 0.05 * k, 0.1 * k, 1.1), (4.0, 0.0, 1.1)) for k in range(5)])
    cap = write_point_target_capture(d / "scan.capture.h5", RADAR, TARGETS, T, noise_std=1e-3, seed=2)
    dense = PointCloud(np.random.default_rng(0).normal(size=(300, 3))).save(d / "dense.ply")
    return cap, dense


def columns(path) -> dict:
    """{entity path: (frame sequence values or None for static, {component: list of values})}."""
    from rerun.chunk import RrdReader

    out = {}
    for chunk in RrdReader(path).stream():
        rb = chunk.to_record_batch()
        frames, comps = out.setdefault(chunk.entity_path, ([], {}))
        if "frame" in rb.schema.names:
            frames.extend(rb.column("frame").to_pylist())
        for name in rb.schema.names:
            if name not in ("frame", "log_time", "time", "rerun.controls.RowId"):
                comps.setdefault(name, []).extend(rb.column(name).to_pylist())
    return out


def test_recording_read_back_holds_poses_points_profiles_and_clouds(scan, tmp_path, capsys):
    cap_path, dense = scan
    out = tmp_path / "scan.rrd"
    assert main(["view", str(cap_path), str(dense), "--rrd", str(out), "--no-progress"]) == 0
    assert capsys.readouterr().out.startswith(f"{out}: world/radar (5), world/ground_truth (2)")
    assert not (tmp_path / "scan.png").exists()      # --rrd alone writes the recording only
    got = columns(out)
    with Capture.open(cap_path) as cap:
        T = np.asarray(cap.world_T_radar)
        gt = cap.ground_truth
    frames, comps = got["/world/radar"]
    assert frames == [0, 1, 2, 3, 4]
    np.testing.assert_allclose(np.array(comps["Transform3D:translation"]).reshape(5, 3), T[:, :3, 3], atol=1e-6)
    np.testing.assert_allclose(np.array(comps["Transform3D:mat3x3"]).reshape(5, 3, 3).transpose(0, 2, 1),
                               T[:, :3, :3], atol=1e-6)   # rerun stores the matrix column-major
    coarse = image_capture(cap_path, progress=False)
    frames, comps = got["/world/coarse"]
    for f, pts in zip(frames, comps["Points3D:positions"]):
        np.testing.assert_allclose(np.array(pts).reshape(-1, 3), coarse.xyz[coarse.frame == f], atol=1e-6)
    assert sorted(frames) == [0, 1, 2, 3, 4] and sum(len(p) for p in comps["Points3D:positions"]) == len(coarse)
    frames, comps = got["/radar/range_profile"]
    profiles = [np.array(v[0]["buffer"]) for v in comps["BarChart:values"]]
    bins = np.array(got["/radar/range_bins_m"][1]["range_m"][0])
    d = np.linalg.norm(TARGETS[0] - T[0, :3, 3])      # the nearer target is the stronger (1/R^2 both ways)
    assert len(profiles) == 5 and abs(bins[np.argmax(profiles[0][1:]) + 1] - d) <= RADAR.range_bin
    np.testing.assert_allclose(np.array(got["/world/ground_truth"][1]["Points3D:positions"][0]), gt)
    np.testing.assert_allclose(np.array(got["/world/dense"][1]["Points3D:positions"][0]), PointCloud.load(dense).xyz)
    assert got["/world/ground_truth"][0] == [] and got["/world/trajectory"][0] == []   # static


def test_rrd_needs_the_rrd_extension(scan, tmp_path, capsys):
    assert main(["view", str(scan[0]), "--rrd", str(tmp_path / "x.rerun")]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "x.rerun: a rerun recording ends in .rrd" in err

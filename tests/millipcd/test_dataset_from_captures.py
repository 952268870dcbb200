import json

import numpy as np

from millipcd.cli.main import main
from millipcd.radar import IWR6843ISK
from millipcd.testing.synthetic import look_at, write_point_target_capture


def test_from_captures_cli(tmp_path, capsys):
    wall = np.stack(np.meshgrid([4.0], np.linspace(-2, 4, 25), np.linspace(0.6, 1.8, 4), indexing="ij"), -1).reshape(-1, 3)
    behind = np.array([[-3.0, 0.0, 1.2]])                          # behind the radar: never in the field of view
    poses = np.stack([look_at([0.5, y, 1.2], [4.0, y, 1.2]) for y in np.linspace(-0.5, 2.5, 40)])
    cap = write_point_target_capture(tmp_path / "real.capture.h5", IWR6843ISK.replace(num_loops=1), wall, poses,
                                     noise_std=1e-3, seed=2, pattern_exponent=2,
                                     ground_truth=np.r_[wall, behind])
    out = tmp_path / "ds"
    assert main(["dataset", "from-captures", str(cap), "-o", str(out), "--poses", "20", "--input-points", "64",
                 "--output-points", "32", "--min-input-points", "4", "--split", "test"]) == 0
    assert "2 patches" in capsys.readouterr().out
    m = json.loads((out / "dataset.json").read_text())
    assert m["counts"] == {"train": 0, "val": 0, "test": 2} and m["input_points"] == 64
    for p in m["patches"]:
        d = np.load(out / p["file"])
        assert d["input"].shape == (64, 3) and d["gt"].shape == (32, 3)
        assert np.all(d["gt"][:, 0] + d["origin"][0] > 3.9)       # only the wall: the point behind is excluded
        assert p["visible_points"] < len(wall) + 1


def test_from_captures_without_ground_truth_is_an_error(tmp_path, capsys):
    from millipcd.capture import CaptureWriter

    p = tmp_path / "nogt.capture.h5"
    radar = IWR6843ISK.replace(num_loops=1)
    with CaptureWriter(p, radar=radar, source="iwr6843") as w:
        w.append(np.zeros(radar.frame_shape, np.complex64), 0.0, np.eye(4))
    assert main(["dataset", "from-captures", str(p), "-o", str(tmp_path / "ds")]) == 1
    assert "nogt.capture.h5: capture has no ground truth" in capsys.readouterr().err

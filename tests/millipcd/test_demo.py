"""`millipcd demo` end to end at a small size: every output file, and metrics that follow the protocol
(precision / recall / F of the range-gated coarse cloud and of the network's cloud, against the same truth)."""

import json

import pytest

from millipcd.capture import Capture
from millipcd.cli.main import main
from millipcd.metrics import gate_to_range, l1_chamfer, precision_recall_f
from millipcd.ply import read_ply
from millipcd.workflows.demo import summary_text

pytestmark = pytest.mark.slow


def test_demo_writes_its_outputs_and_honest_metrics(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "-o", str(out), "--seconds", "1"]) == 0
    for name in ("scan.capture.h5", "coarse.ply", "dense.ply", "ground_truth.ply", "demo.png", "viewer.html",
                 "metrics.json"):
        assert (out / name).is_file(), name
    m = json.loads((out / "metrics.json").read_text())
    assert m["frames"] == 50 and m["coarse_gate_m"] == m["ground_truth_max_range_m"] == 5.0
    # the metrics are those of the files it wrote: recomputed from the PLYs and the capture's path
    gt, _ = read_ply(out / "ground_truth.ply")
    coarse, _ = read_ply(out / "coarse.ply")
    dense, _ = read_ply(out / "dense.ply")
    with Capture(out / "scan.capture.h5") as cap:
        gated = coarse[gate_to_range(coarse, cap.world_T_radar[:, :3, 3], 5.0)]
    assert m["ground_truth_points"] == len(gt) > 0
    for name, xyz in (("coarse", gated), ("coarse_ungated", coarse), ("dense", dense)):
        assert m[name]["points"] == len(xyz) > 0, name
        for d in (0.1, 0.2, 0.3):
            p, r, f = precision_recall_f(xyz, gt, d)
            assert [m[name][f"{k}_{d}"] for k in ("precision", "recall", "f")] == pytest.approx([p, r, f], abs=1e-4)
        assert m[name]["l1_chamfer"] == pytest.approx(l1_chamfer(xyz, gt), abs=1e-4)
    printed = capsys.readouterr().out
    assert summary_text(m) in printed            # what it prints is what it measured (the README's block)

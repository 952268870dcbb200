"""`millipcd demo` end to end at a small size: every output file, and metrics that follow the protocol
(precision / recall / F of the range-gated coarse cloud and of the network's cloud, against the same truth)."""

import json

import pytest

from millipcd.cli.main import main

pytestmark = pytest.mark.slow


def test_demo_writes_its_outputs_and_honest_metrics(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "-o", str(out), "--seconds", "1"]) == 0
    for name in ("scan.capture.h5", "coarse.ply", "dense.ply", "ground_truth.ply", "demo.png", "viewer.html",
                 "metrics.json"):
        assert (out / name).is_file(), name
    m = json.loads((out / "metrics.json").read_text())
    assert m["frames"] == 50 and m["coarse_gate_m"] == m["ground_truth_max_range_m"] == 5.0
    for cloud in ("coarse", "coarse_ungated", "dense"):
        v = m[cloud]
        assert 0 <= v["precision_0.2"] <= 1 and 0 <= v["recall_0.2"] <= 1 and v["points"] > 0
        assert v["precision_0.1"] <= v["precision_0.2"] <= v["precision_0.3"]   # a larger threshold admits more
    assert m["coarse"]["points"] <= m["coarse_ungated"]["points"]                 # the gate only removes
    printed = capsys.readouterr().out
    assert "F@0.2 m" in printed and "traditional gated to the same 5 m" in printed

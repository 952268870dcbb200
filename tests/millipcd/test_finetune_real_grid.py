"""benchmarks/finetune_real_grid.py on a reduced real grid (3 x 8): split into vertical halves, fine-tune on
one, score on the other, both ways, on the network input hw grid-scan makes (pairs of vertically adjacent
positions). The recording is read from ../shared (the ``grid_dir`` fixture): a skip
when it is missing, a failure under CI=true (tests/ci.py)."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

pytestmark = pytest.mark.slow
SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "finetune_real_grid.py"


def test_half_aperture_fine_tune_on_a_reduced_grid(grid_dir, tmp_path):
    from millipcd.capture import Capture
    from millipcd.weights import default_checkpoint

    out = tmp_path / "ft"
    cmd = [sys.executable, str(SCRIPT), "--out", str(out), "--recording", str(grid_dir), "--positions", "3x8",
           "--patch-poses", "4", "--epochs", "3", "--lr", "1e-3", "--batch-size", "2", "--quiet"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=1500)
    assert r.returncode == 0, r.stderr[-3000:]
    result = json.loads(r.stdout.strip().splitlines()[-1])
    assert result["benchmark"] == "finetune_real_grid" and "cpu" in result["machine"]
    assert Path(result["checkpoint"]) == default_checkpoint()
    assert result["frames_per_half"] == 12 and result["depth_points"] > 1000
    # 3 stops x 4 positions per half, stacked in vertical pairs: 6 frames of a two-row array
    assert result["network_frames_per_half"] == 6 and result["stacked_rows"] == 2
    assert [(f["train"], f["test"]) for f in result["folds"]] == [("lower", "upper"), ("upper", "lower")]
    for fold in result["folds"]:
        assert fold["train_patches"] == 2             # 6 frames in windows of 4 every 2
        assert set(fold["scores"]) == {"coarse", "shipped", "shipped_patches", "finetuned"}
        for name, s in fold["scores"].items():
            assert s["points"] > 0, name
            for k in ("precision", "recall", "f"):
                assert 0 <= s[k] <= 1, (name, k)
            assert np.isfinite(s["l1_chamfer"]) and s["l1_chamfer"] > 0, name
        # the fine-tune learns its half: the Chamfer loss it trains (the score head is frozen) falls below its
        # first epoch's (on two augmented patches an epoch's loss is noisy, so not necessarily the last), and
        # the L1-Chamfer of its fit to the unaugmented patches falls
        assert min(fold["train_chamfer"][1:]) < fold["train_chamfer"][0], fold["train_chamfer"]
        assert fold["fit_after"]["l1_chamfer"] < fold["fit_before"]["l1_chamfer"], fold
    # the halves are the lower and upper vertical positions of every stop, disjoint, with the depth cloud
    with Capture(out / "lower.capture.h5") as lo, Capture(out / "upper.capture.h5") as up:
        a, b = lo.provenance["half"]["frames"], up.provenance["half"]["frames"]
        assert sorted(a + b) == list(range(24)) and not set(a) & set(b)
        assert lo.world_T_radar[:, 2, 3].max() < up.world_T_radar[:, 2, 3].min()
        assert len({round(y, 4) for y in lo.world_T_radar[:, 1, 3]}) == 3     # all three stops in each half
        np.testing.assert_array_equal(lo.ground_truth, up.ground_truth)
    # the network's input of a half: its positions two at a time, one frame of twice the channels at the
    # lower position's pose, with the same ground truth
    with Capture(out / "lower.capture.h5") as lo, Capture(out / "lower.rows.capture.h5") as rows:
        assert rows.num_frames == lo.num_frames // 2 and rows.adc.shape[2] == 2 * lo.adc.shape[2]
        np.testing.assert_array_equal(rows.world_T_radar, lo.world_T_radar[::2])
        assert len(set(np.round(rows.radar.virtual_positions[:, 2], 6))) == 2
        np.testing.assert_array_equal(rows.ground_truth, lo.ground_truth)
    # the fine-tuned weights started from the shipped ones and moved, all but the frozen score head
    shipped = torch.load(default_checkpoint(), map_location="cpu", weights_only=False)["model"]
    (run,) = out.glob("finetune_lower_*")
    tuned = torch.load(run / "last.pt", map_location="cpu", weights_only=False)
    assert Path(tuned["train_config"]["init"]) == default_checkpoint() and result["settings"]["freeze"] == ["score"]
    moved = {k for k in shipped if not torch.equal(shipped[k], tuned["model"][k])}
    assert moved and not any(k.startswith("score.") for k in moved), sorted(moved)[:5]

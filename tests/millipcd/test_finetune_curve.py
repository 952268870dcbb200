"""benchmarks/finetune_curve.py --quick: pretrain on A, fine-tune and train from scratch on B, score B test."""

import json
import shutil
import sys
from pathlib import Path

import pytest
import torch

from tests.conftest import load_script

pytestmark = pytest.mark.slow


def _curve(argv, capsys) -> dict:
    """The benchmark's command line (its ``main``) in this process, not a fresh interpreter: the last line
    it prints, the JSON result."""
    assert load_script("benchmarks/finetune_curve.py").main(argv) == 0
    return json.loads(capsys.readouterr().out.strip().splitlines()[-1])


def test_quick_curve_runs_end_to_end_and_resumes(tmp_path, capsys, monkeypatch, one_torch_thread):
    monkeypatch.setattr(sys, "path", list(sys.path))      # the benchmark puts benchmarks/ first on the path
    out = tmp_path / "ft"
    argv = ["--out", str(out), "--quick", "--quiet", "--workers", "1"]
    result = _curve(argv, capsys)
    assert [r["k"] for r in result["rows"]] == [0, 1]
    assert "scratch" not in result["rows"][0] and result["rows"][1]["scratch"]["patches"] >= 1
    # the k=1 subset trains on one B room and keeps B's test patches
    sub = json.loads((out / "data_B_k1" / "dataset.json").read_text())
    assert len(sub["train_rooms"]) == 1 and sub["counts"]["test"] == result["rows"][1]["finetuned"]["patches"]
    assert json.loads((out / "data_B_k0" / "dataset.json").read_text())["counts"]["train"] == 0
    # fine-tuning started from the pretrained weights and moved them; from scratch is another network
    pre, tuned, scratch = (torch.load(out / d / "last.pt", map_location="cpu", weights_only=False)
                           for d in ("pretrain_A", "finetune_k1", "scratch_k1"))
    assert Path(tuned["train_config"]["init"]) == out / "pretrain_A" / "last.pt"
    assert scratch["train_config"]["init"] is None
    assert any(not torch.equal(pre["model"][k], tuned["model"][k]) for k in pre["model"])
    # every step is skipped on a second run: the same figures
    again = _curve(argv, capsys)
    assert json.dumps(again["rows"]) == json.dumps(result["rows"])
    # a variant beside it (score head frozen, another rate): its own fine-tune folder, the same data, pretrained
    # network and from-scratch run; the frozen block keeps the pretrained weights, the others move
    frozen = _curve(argv + ["--ks", "1", "--freeze", "score", "--finetune-lr", "3e-3", "--tag", "_frozen"], capsys)
    assert frozen["rows"][0]["scratch"] == result["rows"][1]["scratch"]
    ft = torch.load(out / "finetune_frozen_k1" / "last.pt", map_location="cpu", weights_only=False)
    assert list(ft["train_config"]["freeze"]) == ["score"] and ft["train_config"]["lr"] == 3e-3
    score_keys = [k for k in pre["model"] if k.startswith("score.")]
    assert score_keys and all(torch.equal(pre["model"][k], ft["model"][k]) for k in score_keys)
    assert any(not torch.equal(pre["model"][k], ft["model"][k]) for k in pre["model"] if not k.startswith("score."))
    # a second training seed: fine-tune and from-scratch runs of its own beside the first seed's
    seeded = _curve(argv + ["--ks", "1", "--train-seed", "1"], capsys)
    s1 = torch.load(out / "scratch_seed1_k1" / "last.pt", map_location="cpu", weights_only=False)
    assert s1["train_config"]["seed"] == 1 and (out / "finetune_seed1_k1" / "last.pt").is_file()
    assert seeded["rows"][0]["scratch"]["patches"] == result["rows"][1]["scratch"]["patches"]
    # a given A dataset and A-trained checkpoint (a study's): nothing pretrained or built for A, B cut with A's
    # patch settings, the given checkpoint fine-tuned, from scratch of its preset
    # (B is the first run's, copied: its build resumes only if B's settings are A's, and nothing is simulated)
    out2 = tmp_path / "ft2"
    shutil.copytree(out / "data_B", out2 / "data_B")
    given = _curve(["--out", str(out2), "--quick", "--quiet", "--workers", "1", "--ks", "1",
                    "--data-a", str(out / "data_A"), "--pretrained", str(out / "pretrain_A" / "last.pt")], capsys)
    assert not (out2 / "pretrain_A").exists() and not (out2 / "data_A").exists()
    assert given["pretrained"] == str(out / "pretrain_A" / "last.pt") and [r["k"] for r in given["rows"]] == [1]
    b2 = json.loads((out2 / "data_B" / "build.json").read_text())
    assert b2["patch"] == json.loads((out / "data_A" / "build.json").read_text())["patch"]
    tuned2 = torch.load(out2 / "finetune_k1" / "last.pt", map_location="cpu", weights_only=False)
    scratch2 = torch.load(out2 / "scratch_k1" / "last.pt", map_location="cpu", weights_only=False)
    assert Path(tuned2["train_config"]["init"]) == out / "pretrain_A" / "last.pt"
    assert scratch2["train_config"]["preset"] == pre["train_config"]["preset"]


def test_paired_comparison_is_per_patch(monkeypatch):
    monkeypatch.setattr(sys, "path", list(sys.path))
    paired = load_script("benchmarks/finetune_curve.py").paired
    a = {"per_patch_f": {"p0": 0.8, "p1": 0.5, "p2": 0.7, "only_a": 1.0}}
    b = {"per_patch_f": {"p0": 0.6, "p1": 0.6, "p2": 0.7, "only_b": 0.0}}
    # only the patches both scored; a tie is not "higher"
    assert paired(a, b) == {"mean_df": round((0.2 - 0.1 + 0.0) / 3, 4), "higher": 1, "patches": 3}

"""Training: the small preset overfits a few patches, resume is exact, fine-tuning freezes, CLI works."""

import json

import pytest
import torch

from millipcd.cli.main import main
from millipcd.data import write_toy_dataset
from millipcd.model import load_checkpoint, read_checkpoint
from millipcd.train import train


pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def tiny_data(tmp_path_factory):
    """4 train + 2 val toy patches, 64 points in, 128 out (the small preset adapts its ratios)."""
    return write_toy_dataset(tmp_path_factory.mktemp("data") / "ds", n_train=4, n_val=2,
                             input_points=64, output_points=128, seed=3)


FAST = dict(batch_size=2, emd_points=64, val_every=1, progress=False)


def test_small_preset_overfits_a_handful_of_patches(tmp_path):
    # 4 patches, no validation split: validation reports the fit of the training patches themselves.
    data = write_toy_dataset(tmp_path / "ds", n_train=4, n_val=0, input_points=256, output_points=512, seed=0)
    summary = train(data, tmp_path / "run", epochs=40, batch_size=4, lr=2e-3, augment=False,
                    emd_points=128, val_every=10, progress=False)
    rows = [json.loads(line) for line in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    first, last = rows[0]["val_l1_chamfer"], summary["final_val_l1_chamfer"]
    assert rows[0]["epoch"] == 0 and rows[-1]["epoch"] == 40
    assert last < 0.5 * first, (first, last)
    assert rows[-1]["train"]["total"] < rows[1]["train"]["total"]
    assert (tmp_path / "run" / "loss_curve.png").stat().st_size > 1000


def test_resume_reproduces_the_uninterrupted_run_exactly(tiny_data, tmp_path):
    train(tiny_data, tmp_path / "a", epochs=2, **FAST)
    train(tiny_data, tmp_path / "b", epochs=1, **FAST)
    summary = train(None, tmp_path / "b", epochs=2, resume=True, progress=False)
    assert summary["epoch"] == 2
    a, b = read_checkpoint(tmp_path / "a" / "last.pt"), read_checkpoint(tmp_path / "b" / "last.pt")
    assert a["epoch"] == b["epoch"] == 2 and a["global_step"] == b["global_step"] == 4
    for k in a["model"]:
        assert torch.equal(a["model"][k], b["model"][k]), k
    ra = [json.loads(line) for line in (tmp_path / "a" / "metrics.jsonl").read_text().splitlines()]
    rb = [json.loads(line) for line in (tmp_path / "b" / "metrics.jsonl").read_text().splitlines()]
    assert [r["epoch"] for r in rb] == [0, 1, 2]
    assert ra[2]["train"] == rb[2]["train"] and ra[2]["val_l1_chamfer"] == rb[2]["val_l1_chamfer"]


def test_checkpoint_contents_and_loader(tiny_data, tmp_path):
    train(tiny_data, tmp_path / "run", epochs=1, **FAST)
    state = read_checkpoint(tmp_path / "run" / "best.pt")
    for key in ("model", "optimizer", "scheduler", "epoch", "model_config", "train_config", "dataset_hash"):
        assert key in state
    model, cfg = load_checkpoint(tmp_path / "run" / "last.pt")
    assert (cfg.input_points, cfg.output_points, cfg.ratios) == (64, 128, (1, 2, 2))
    dense = model.reconstruct(torch.randn(3, 64, 3))
    assert dense.shape == (3, 128, 3)
    with pytest.raises(FileExistsError, match="already holds a run"):
        train(tiny_data, tmp_path / "run", epochs=1, **FAST)


def test_learning_rate_halves_every_step_epochs(tiny_data, tmp_path):
    train(tiny_data, tmp_path / "run", epochs=3, lr=1e-3, lr_step_epochs=1, **FAST)
    rows = [json.loads(line) for line in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()][1:]
    assert [r["lr"] for r in rows] == pytest.approx([5e-4, 2.5e-4, 1.25e-4])


def test_fine_tuning_keeps_frozen_blocks(tiny_data, tmp_path):
    train(tiny_data, tmp_path / "pre", epochs=1, **FAST)
    train(tiny_data, tmp_path / "ft", epochs=1, init=tmp_path / "pre" / "last.pt",
          freeze=("score", "extractor"), lr=1e-3, **FAST)
    pre, ft = read_checkpoint(tmp_path / "pre" / "last.pt")["model"], read_checkpoint(tmp_path / "ft" / "last.pt")["model"]
    for k in pre:
        same = torch.equal(pre[k], ft[k])
        assert same == k.startswith(("score.", "extractor.")), k
    with pytest.raises(ValueError, match="freeze needs init"):
        train(tiny_data, tmp_path / "x", epochs=1, freeze=("score",), **FAST)


def test_cli_train_and_errors(tiny_data, tmp_path, capsys):
    rc = main(["train", "--data", str(tiny_data), "-o", str(tmp_path / "run"), "--epochs", "1", "--preset", "small",
               "--batch-size", "2", "--emd-points", "64", "--no-score-predictor", "--quiet"])
    assert rc == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["epoch"] == 1
    _, cfg = load_checkpoint(summary["last"])
    assert cfg.use_score is False
    assert torch.load(summary["last"], weights_only=True)["train_config"]["lr"] == 1e-4   # --lr's MilliPCD default
    assert main(["train", "--model", "deeppoint", "--data", str(tiny_data), "-o", str(tmp_path / "dp"),
                 "--epochs", "1", "--batch-size", "2", "--quiet"]) == 0
    assert "deeppoint" in json.dumps(torch.load(tmp_path / "dp" / "last.pt", weights_only=True)["format"])
    capsys.readouterr()
    # the default preset is the shipped local surface decoder, which cannot drop its score predictor
    assert main(["train", "--data", str(tiny_data), "-o", str(tmp_path / "surf"), "--epochs", "1",
                 "--batch-size", "2", "--quiet"]) == 0
    assert load_checkpoint(tmp_path / "surf" / "last.pt")[1].decoder == "local"
    capsys.readouterr()
    assert main(["train", "--data", str(tiny_data), "-o", str(tmp_path / "ns"), "--no-score-predictor", "--quiet"]) == 1
    assert "needs the score predictor" in capsys.readouterr().err
    assert main(["train", "--data", str(tmp_path / "missing"), "-o", str(tmp_path / "r2"), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "missing/dataset.json" in err and len(err.strip().splitlines()) == 1


def test_dataset_sizes_the_model_cannot_take_are_named(tmp_path):
    data = write_toy_dataset(tmp_path / "ds", n_train=2, n_val=0, input_points=64, output_points=100)
    with pytest.raises(ValueError, match=r"dataset.json: output_points 100 is not num_seeds 32 times a power of two"):
        train(data, tmp_path / "run", epochs=1, **FAST)

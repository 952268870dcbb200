"""DeepPoint baseline: shapes, a training loss that falls on a toy set, exact resume, checkpoints, CLI hook;
its training is the shared loop's (millipcd.train.train_loop with DeepPointStep)."""

import dataclasses
import json

import numpy as np
import pytest
import torch

from millipcd.baselines.deeppoint import DeepPoint, DeepPointConfig, load_deeppoint, train_deeppoint
from millipcd.data import write_toy_dataset

TINY = dict(encoder=(32, 64), decoder=(64,), disc_encoder=(32, 64), disc_head=(32,))


pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def tiny_data(tmp_path_factory):
    return write_toy_dataset(tmp_path_factory.mktemp("data") / "ds", n_train=4, n_val=2,
                             input_points=64, output_points=128, seed=3)


def _rows(run):
    return [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]


def test_generator_outputs_as_many_points_as_it_takes_in_metres():
    model = DeepPoint(DeepPointConfig(**TINY)).eval()
    for n in (17, 100):
        x = torch.randn(2, n, 3) * 3 + 10.0
        y = model(x)
        assert y.shape == (2, n, 3)
        # offsets are bounded (blocks x offset_scale normalised units): the output stays near the input
        rms = ((x - x.mean(1, keepdim=True)) ** 2).sum(-1).mean(1).sqrt()
        assert ((y - x).norm(dim=-1).amax(1) <= 2 * 0.5 * np.sqrt(3) * rms + 1e-5).all()
    one = model.reconstruct(np.random.default_rng(0).random((30, 3)))
    assert isinstance(one, np.ndarray) and one.shape == (30, 3) and one.dtype == np.float32
    assert model.discriminator(torch.randn(3, 55, 3), torch.randn(3, 20, 3)).shape == (3,)


def test_training_loss_falls_on_a_toy_set(tmp_path):
    data = write_toy_dataset(tmp_path / "ds", n_train=4, n_val=0, input_points=128, output_points=256, seed=0)
    summary = train_deeppoint(data, tmp_path / "run", epochs=20, batch_size=4, augment=False, val_every=10,
                              progress=False, model_options=TINY)
    rows = _rows(tmp_path / "run")
    assert [r["epoch"] for r in rows] == list(range(21))
    assert summary["final_val_l1_chamfer"] < 0.95 * rows[0]["val_l1_chamfer"], (rows[0], summary)
    assert rows[-1]["train"]["total"] < 0.9 * rows[1]["train"]["total"]
    assert {"adversarial", "discriminator", "chamfer_normalised", "l1_chamfer"} <= set(rows[-1]["train"])
    assert summary["best_epoch"] in (10, 20)


def test_resume_reproduces_the_uninterrupted_run_exactly(tiny_data, tmp_path):
    fast = dict(batch_size=2, val_every=1, progress=False, model_options=TINY)
    train_deeppoint(tiny_data, tmp_path / "a", epochs=2, **fast)
    train_deeppoint(tiny_data, tmp_path / "b", epochs=1, **fast)
    summary = train_deeppoint(None, tmp_path / "b", epochs=2, resume=True, progress=False)
    assert summary["epoch"] == 2
    a = torch.load(tmp_path / "a" / "last.pt", weights_only=True)
    b = torch.load(tmp_path / "b" / "last.pt", weights_only=True)
    assert a["global_step"] == b["global_step"] == 4
    for k in a["model"]:
        assert torch.equal(a["model"][k], b["model"][k]), k
    ra, rb = _rows(tmp_path / "a"), _rows(tmp_path / "b")
    assert [r["epoch"] for r in rb] == [0, 1, 2]
    assert ra[2]["train"] == rb[2]["train"] and ra[2]["val_l1_chamfer"] == rb[2]["val_l1_chamfer"]
    with pytest.raises(FileExistsError, match="already holds a run"):
        train_deeppoint(tiny_data, tmp_path / "a", epochs=1, **fast)


VALIDATION_KEYS = {f"{split}_{k}" for split in ("val", "train") for k in ("l1_chamfer", "precision", "recall", "f")}


def test_deeppoint_runs_in_the_shared_training_loop(tiny_data, tmp_path):
    """DeepPoint's run folder is the one training loop's (millipcd.train.train_loop): MilliPCD's metrics
    fields, loss_curve.png, best.pt by validation L1-Chamfer, the summary's keys."""
    from millipcd.train import train_loop
    from millipcd.baselines.deeppoint import DeepPointStep

    summary = train_loop(DeepPointStep(), tiny_data, tmp_path / "run", epochs=2, batch_size=2, progress=False,
                         options=dict(val_every=1, model_options=TINY))
    rows = _rows(tmp_path / "run")
    assert set(rows[0]) == {"epoch", "step"} | VALIDATION_KEYS
    assert set(rows[1]) == set(rows[2]) == {"epoch", "step", "lr", "train", "samples_per_s", "epoch_s"} | VALIDATION_KEYS
    assert rows[2]["lr"] == 1e-3 and rows[2]["step"] == 4
    assert (tmp_path / "run" / "loss_curve.png").stat().st_size > 1000
    assert summary["select_by"] == "l1_chamfer" and summary["validated_on"] == "val"
    best = min(rows[1:], key=lambda r: r["val_l1_chamfer"])
    assert summary["best_epoch"] == best["epoch"] and summary["best_val_l1_chamfer"] == best["val_l1_chamfer"]
    assert summary["final_val_f"] == rows[2]["val_f"]
    state = torch.load(tmp_path / "run" / "best.pt", weights_only=True)
    assert state["format"] == "deeppoint-checkpoint" and state["epoch"] == best["epoch"]
    assert {"opt_g", "opt_d", "train_config", "dataset_hash", "best_val_f"} <= set(state)
    json.dumps(state["train_config"])   # plain JSON


def test_checkpoint_loader_and_foreign_files(tiny_data, tmp_path):
    train_deeppoint(tiny_data, tmp_path / "run", epochs=1, batch_size=2, progress=False, model_options=TINY)
    model, cfg = load_deeppoint(tmp_path / "run" / "best.pt")
    assert (cfg.input_points, cfg.output_points, cfg.encoder) == (64, 128, (32, 64))
    assert not model.training
    torch.save({"format": "millipcd-checkpoint", "version": 1}, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="other.pt: not a DeepPoint checkpoint"):
        load_deeppoint(tmp_path / "other.pt")
    with pytest.raises(FileNotFoundError, match="missing.pt"):
        load_deeppoint(tmp_path / "missing.pt")


def _train_args(argv):
    """``millipcd train ARGV`` through the real command-line parser (millipcd.cli.main)."""
    from millipcd.cli.main import build_parser

    return build_parser().parse_args(["train", *argv])


def test_cli_train_deeppoint_through_the_real_parser(tiny_data, tmp_path, capsys):
    """`millipcd train --model deeppoint` takes the DeepPoint options; an explicit --lr is used (1e-4 too)."""
    from millipcd.cli.main import main

    run = tmp_path / "run"
    assert main(["train", "--model", "deeppoint", "--data", str(tiny_data), "-o", str(run), "--epochs", "1",
                 "--batch-size", "2", "--adv-weight", "0.1", "--lr-d", "3e-4", "--lr", "1e-4", "--quiet"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["epoch"] == 1
    state = torch.load(run / "last.pt", weights_only=True)
    assert state["train_config"]["adv_weight"] == 0.1 and state["train_config"]["lr_d"] == 3e-4
    assert state["train_config"]["lr"] == 1e-4          # given explicitly, though it is MilliPCD's default
    assert main(["train", "--model", "deeppoint", "--resume", str(run), "--epochs", "2", "--quiet"]) == 0
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["epoch"] == 2
    assert main(["train", "--model", "deeppoint", "--data", str(tiny_data)]) == 1
    assert "--data DIR and -o RUN are required" in capsys.readouterr().err


def test_cli_train_deeppoint_defaults(tiny_data, tmp_path, capsys):
    """Without --lr/--lr-d/--adv-weight DeepPoint keeps its own defaults (DeepPointTrainConfig)."""
    from millipcd.cli.main import main

    args = _train_args(["--model", "deeppoint", "--data", str(tiny_data), "-o", str(tmp_path / "run")])
    assert args.lr is None                              # the models' defaults differ: each keeps its own
    assert (args.lr_d, args.adv_weight) == (1e-4, 0.01)
    assert main(["train", "--model", "deeppoint", "--data", str(tiny_data), "-o", str(tmp_path / "run"),
                 "--epochs", "1", "--batch-size", "2", "--quiet"]) == 0
    capsys.readouterr()
    cfg = torch.load(tmp_path / "run" / "last.pt", weights_only=True)["train_config"]
    assert (cfg["lr"], cfg["lr_d"], cfg["adv_weight"], cfg["select_by"]) == (1e-3, 1e-4, 0.01, "l1_chamfer")


@pytest.mark.parametrize("model, argv, text", [
    ("millipcd", ["--adv-weight", "0.1"], "--adv-weight applies to --model deeppoint only"),
    ("millipcd", ["--lr-d", "1e-4", "--adv-weight", "0.01"], "--lr-d and --adv-weight apply to --model deeppoint only"),
    ("deeppoint", ["--alpha", "1"], "--alpha applies to --model millipcd only"),      # the default value too
    ("deeppoint", ["--preset", "small"], "--preset applies to --model millipcd only"),
    ("deeppoint", ["--model-option", "input_seeds=8"], "--model-option input_seeds=...: 'input_seeds' is not a field "
     "of the model config (fields: input_points, output_points, blocks, encoder, decoder, offset_scale, "
     "disc_encoder, disc_head)"),
    ("deeppoint", ["--model-option", "blocks=1.5"], "--model-option blocks=1.5: expected int like the preset's 2"),
    ("deeppoint", ["--no-score-predictor"], "--no-score-predictor applies to --model millipcd only"),
])
def test_cli_options_of_the_other_model_are_a_one_line_error(tiny_data, tmp_path, capsys, model, argv, text):
    from millipcd.cli.main import main

    assert main(["train", "--model", model, "--data", str(tiny_data), "-o", str(tmp_path / "run"), *argv]) == 1
    err = capsys.readouterr().err
    assert err == f"millipcd train: error: {text}\n"
    assert not (tmp_path / "run").exists()


def test_cli_deeppoint_options_are_checked_for_type(tiny_data, tmp_path, capsys):
    from millipcd.cli.main import main

    for argv, text in ((["--lr-d", "0"], "argument --lr-d: must be > 0"),
                       (["--adv-weight", "-1"], "argument --adv-weight: must be >= 0"),
                       (["--adv-weight", "x"], "argument --adv-weight: expected a number")):
        with pytest.raises(SystemExit) as e:
            main(["train", "--model", "deeppoint", "--data", str(tiny_data), "-o", str(tmp_path / "run"), *argv])
        assert e.value.code == 2
        err = capsys.readouterr().err
        assert text in err and len(err.strip().splitlines()) == 1, err


def test_cli_resume_refuses_settings_it_would_ignore(tiny_data, tmp_path, capsys):
    from millipcd.cli.main import main

    run = tmp_path / "run"
    assert main(["train", "--model", "deeppoint", "--data", str(tiny_data), "-o", str(run), "--epochs", "1",
                 "--batch-size", "2", "--quiet"]) == 0
    capsys.readouterr()
    assert main(["train", "--model", "deeppoint", "--resume", str(run), "--epochs", "2", "--lr", "1e-2"]) == 1
    assert "--lr: a resumed run keeps the settings it was started with" in capsys.readouterr().err
    assert torch.load(run / "last.pt", weights_only=True)["epoch"] == 1


def test_config_of_an_older_checkpoint_reads_model_as_model_options():
    from millipcd.baselines.deeppoint_config import DeepPointTrainConfig

    cfg = DeepPointTrainConfig.from_dict({"epochs": 3, "model": {"blocks": 1}})
    assert cfg.model_options == {"blocks": 1} and cfg.epochs == 3 and cfg.select_by == "l1_chamfer"
    assert DeepPointTrainConfig.from_dict(dataclasses.asdict(cfg)) == cfg

"""DDP under torchrun with two CPU processes (gloo): same result as one process with the global batch."""

import json
import subprocess
import sys
import textwrap

import pytest
import torch

from millipcd.data import write_toy_dataset
from millipcd.model import MilliPCD, ModelConfig, read_checkpoint
from millipcd.train import train

SCRIPT = textwrap.dedent("""
    import json, sys, torch
    torch.set_num_threads(1)
    from millipcd.train import train
    s = train(sys.argv[1], sys.argv[2], epochs=2, batch_size=2, lr=1e-3, emd_points=1024, val_every=1,
              augment=True, progress=False)
    print("SUMMARY", torch.distributed.is_initialized(), json.dumps(s))
""")


@pytest.mark.slow
def test_two_process_ddp_equals_one_process_with_the_global_batch(tmp_path):
    # Rank r takes samples perm[r::2]: with 2 per rank, each step sees the same 4 samples as one process
    # with batch 4, and DDP averages the gradients. EMD on all 128 points (emd_points >= N) makes the
    # loss independent of the per-rank subsample draw, so the two runs agree up to float rounding.
    data = write_toy_dataset(tmp_path / "ds", n_train=8, n_val=2, input_points=64, output_points=128, seed=4)
    script = tmp_path / "ddp_train.py"
    script.write_text(SCRIPT)
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node=2",
           str(script), str(data), str(tmp_path / "ddp")]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.count("SUMMARY") == 2

    torch.set_num_threads(1)
    train(data, tmp_path / "single", epochs=2, batch_size=4, lr=1e-3, emd_points=1024, val_every=1,
          augment=True, progress=False)
    ddp, single = read_checkpoint(tmp_path / "ddp" / "last.pt"), read_checkpoint(tmp_path / "single" / "last.pt")
    assert ddp["global_step"] == single["global_step"] == 4
    # Adam's update m/sqrt(v) turns rounding differences in tiny gradients into visible ones, so compare
    # the gap between the runs with how far training moved the weights (a rank training alone on its
    # half of the data lands ~100 % of that distance away).
    torch.manual_seed(0)
    init = MilliPCD(ModelConfig.from_dict(single["model_config"])).state_dict()
    gap = sum(((ddp["model"][k] - single["model"][k]) ** 2).sum() for k in init).sqrt()
    moved = sum(((single["model"][k] - init[k]) ** 2).sum() for k in init).sqrt()
    assert gap < 0.01 * moved, (gap, moved)
    rows = [json.loads(line) for line in (tmp_path / "ddp" / "metrics.jsonl").read_text().splitlines()]
    srows = [json.loads(line) for line in (tmp_path / "single" / "metrics.jsonl").read_text().splitlines()]
    assert rows[-1]["train"]["total"] == pytest.approx(srows[-1]["train"]["total"], rel=1e-4)


@pytest.mark.slow
@pytest.mark.parametrize("fit", ["millipcd.train import train", "millipcd.baselines.deeppoint import train_deeppoint as train"])
def test_every_rank_refuses_an_existing_run_folder(tmp_path, fit):
    # Before the fix only rank 0 raised; rank 1 went on to the DDP constructor and waited there for ever
    # (the subprocess timeout is the guard against that hang, not a timed assertion). Both models: the
    # check is the shared loop's (millipcd.train.train_loop).
    data = write_toy_dataset(tmp_path / "ds", n_train=4, n_val=0, input_points=64, output_points=128, seed=4)
    run = tmp_path / "run"
    run.mkdir()
    (run / "last.pt").write_bytes(b"")
    script = tmp_path / "ddp_train.py"
    script.write_text(textwrap.dedent(f"""
        import sys
        from {fit}
        try:
            train(sys.argv[1], sys.argv[2], epochs=1, batch_size=2, progress=False)
        except FileExistsError as e:
            print("REFUSED", e)
            raise SystemExit(3)
    """))
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node=2",
           str(script), str(data), str(run)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=240)
    assert proc.returncode != 0
    assert proc.stdout.count("REFUSED") == 2, (proc.stdout, proc.stderr[-3000:])
    assert "already holds a run" in proc.stdout


DEEPPOINT_SCRIPT = textwrap.dedent("""
    import json, sys, torch
    torch.set_num_threads(1)
    from millipcd.baselines.deeppoint import train_deeppoint
    s = train_deeppoint(sys.argv[1], sys.argv[2], epochs=2, batch_size=int(sys.argv[3]), val_every=1,
                        progress=False, model_options=dict(encoder=(32, 64), decoder=(64,), disc_encoder=(32, 64),
                                                   disc_head=(32,)))
    print("SUMMARY", json.dumps(s))
""")


@pytest.mark.slow
def test_deeppoint_trains_under_ddp_through_the_shared_loop(tmp_path):
    """DeepPoint's GAN step under the shared loop's DDP (gradients averaged per optimiser): the same run as
    one process with the global batch, up to float rounding."""
    data = write_toy_dataset(tmp_path / "ds", n_train=8, n_val=2, input_points=64, output_points=128, seed=4)
    script = tmp_path / "ddp_deeppoint.py"
    script.write_text(DEEPPOINT_SCRIPT)
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node=2",
           str(script), str(data), str(tmp_path / "ddp"), "2"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.count("SUMMARY") == 2
    single = subprocess.run([sys.executable, str(script), str(data), str(tmp_path / "single"), "4"],
                            capture_output=True, text=True, timeout=240)
    assert single.returncode == 0, single.stderr[-3000:]
    ddp, one = (torch.load(tmp_path / r / "last.pt", weights_only=True) for r in ("ddp", "single"))
    assert ddp["global_step"] == one["global_step"] == 4
    for k in one["model"]:
        assert torch.allclose(ddp["model"][k], one["model"][k], atol=1e-4, rtol=1e-3), k
    rows = [json.loads(line) for line in (tmp_path / "ddp" / "metrics.jsonl").read_text().splitlines()]
    srows = [json.loads(line) for line in (tmp_path / "single" / "metrics.jsonl").read_text().splitlines()]
    assert [r["epoch"] for r in rows] == [0, 1, 2]
    assert rows[-1]["train"]["total"] == pytest.approx(srows[-1]["train"]["total"], rel=1e-4)

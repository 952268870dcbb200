"""DDP under torchrun with two CPU processes (gloo): same result as one process with the global batch.

One torchrun launch (the ``ddp`` fixture) does everything the tests compare against, in two fresh processes:
both ranks refuse an existing run folder (MilliPCD, then DeepPoint), then train MilliPCD and DeepPoint. The
one-process references are trained here, in the test's own process."""

import json
import re
import subprocess
import sys
import textwrap

import pytest
import torch

from millipcd.data import write_toy_dataset
from millipcd.model import MilliPCD, ModelConfig, read_checkpoint
from millipcd.train import train

pytestmark = pytest.mark.slow

DEEPPOINT_OPTIONS = dict(encoder=(32, 64), decoder=(64,), disc_encoder=(32, 64), disc_head=(32,))

# argv: dataset, a folder that already holds a run, the MilliPCD run, the DeepPoint run.
# The refusals come first, while the processes are fresh: before the fix only rank 0 raised, and rank 1 went
# on to the DDP constructor and waited there for ever (the subprocess timeout is the guard against that hang,
# not a timed assertion). Both models: the check is the shared loop's (millipcd.train.train_loop).
SCRIPT = textwrap.dedent(f"""
    import json, sys, torch
    torch.set_num_threads(1)
    from millipcd.train import train
    from millipcd.baselines.deeppoint import train_deeppoint
    data, existing, milli, deeppoint = sys.argv[1:5]

    def say(*words):   # one write per line: the two ranks share the pipe, and print writes word by word
        sys.stdout.write(" ".join(map(str, words)) + "\\n")
        sys.stdout.flush()

    def refuse(name, fit):
        try:
            fit(data, existing, epochs=1, batch_size=2, progress=False)
        except FileExistsError as e:
            say("REFUSED", name, e)
    # Each refusal opens train_loop's own process group, which it must close on the way out (a process that
    # exits with a live gloo group can abort); the second opens one after the first was closed (a default group
    # made again read the first one's addresses from torchrun's store: refused connections, or a hang). The
    # script then holds one group for the rest.
    refuse("train", train)
    refuse("train_deeppoint", train_deeppoint)
    say("GROUP_LEFT_OPEN", torch.distributed.is_initialized())
    torch.distributed.init_process_group("gloo")
    s = train(data, milli, epochs=2, batch_size=2, lr=1e-3, emd_points=1024, val_every=1, augment=True,
              progress=False)
    say("SUMMARY", torch.distributed.is_initialized(), json.dumps(s))
    s = train_deeppoint(data, deeppoint, epochs=2, batch_size=2, val_every=1, progress=False,
                        model_options={DEEPPOINT_OPTIONS!r})
    say("DEEPPOINT", json.dumps(s))
    torch.distributed.barrier()
    torch.distributed.destroy_process_group()
""")


@pytest.fixture(scope="module")
def ddp(tmp_path_factory):
    """``(dataset, folder of the runs, the torchrun process)``: 8 training and 2 validation toy patches of 64 ->
    128 points; rank r takes samples perm[r::2], 2 per rank and step."""
    root = tmp_path_factory.mktemp("ddp")
    data = write_toy_dataset(root / "ds", n_train=8, n_val=2, input_points=64, output_points=128, seed=4)
    (root / "existing").mkdir()
    (root / "existing" / "last.pt").write_bytes(b"")
    script = root / "ddp_train.py"
    script.write_text(SCRIPT)
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node=2", str(script),
           str(data), str(root / "existing"), str(root / "ddp"), str(root / "ddp_deeppoint")]
    return data, root, subprocess.run(cmd, capture_output=True, text=True, timeout=480)


def _rows(run):
    return [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]


def test_every_rank_refuses_an_existing_run_folder(ddp):
    _, _, proc = ddp
    for name in ("train", "train_deeppoint"):
        # one line per rank, found anywhere: torchrun's own banner on the same stdout may precede one unbroken
        refused = re.findall(rf"REFUSED {name} [^\n]*", proc.stdout)
        assert len(refused) == 2, (name, proc.stdout, proc.stderr[-3000:])
        assert all("already holds a run" in line for line in refused)
    assert re.findall(r"GROUP_LEFT_OPEN \w+", proc.stdout) == ["GROUP_LEFT_OPEN False"] * 2, proc.stdout


def test_two_process_ddp_equals_one_process_with_the_global_batch(ddp, tmp_path, one_torch_thread):
    # With 2 per rank, each step sees the same 4 samples as one process with batch 4, and DDP averages the
    # gradients. EMD on all 128 points (emd_points >= N) makes the loss independent of the per-rank subsample
    # draw, so the two runs agree up to float rounding.
    data, root, proc = ddp
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.count("SUMMARY") == 2

    train(data, tmp_path / "single", epochs=2, batch_size=4, lr=1e-3, emd_points=1024, val_every=1,
          augment=True, progress=False)
    ddp_ck, single = read_checkpoint(root / "ddp" / "last.pt"), read_checkpoint(tmp_path / "single" / "last.pt")
    assert ddp_ck["global_step"] == single["global_step"] == 4
    # Adam's update m/sqrt(v) turns rounding differences in tiny gradients into visible ones, so compare
    # the gap between the runs with how far training moved the weights (a rank training alone on its
    # half of the data lands ~100 % of that distance away).
    torch.manual_seed(0)
    init = MilliPCD(ModelConfig.from_dict(single["model_config"])).state_dict()
    gap = sum(((ddp_ck["model"][k] - single["model"][k]) ** 2).sum() for k in init).sqrt()
    moved = sum(((single["model"][k] - init[k]) ** 2).sum() for k in init).sqrt()
    assert gap < 0.01 * moved, (gap, moved)
    rows, srows = _rows(root / "ddp"), _rows(tmp_path / "single")
    assert rows[-1]["train"]["total"] == pytest.approx(srows[-1]["train"]["total"], rel=1e-4)


def test_deeppoint_trains_under_ddp_through_the_shared_loop(ddp, tmp_path, one_torch_thread):
    """DeepPoint's GAN step under the shared loop's DDP (gradients averaged per optimiser): the same run as
    one process with the global batch, up to float rounding."""
    from millipcd.baselines.deeppoint import train_deeppoint

    data, root, proc = ddp
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.count("DEEPPOINT") == 2
    train_deeppoint(data, tmp_path / "single", epochs=2, batch_size=4, val_every=1, progress=False,
                    model_options=DEEPPOINT_OPTIONS)
    ddp_ck, one = (torch.load(r / "last.pt", weights_only=True) for r in (root / "ddp_deeppoint", tmp_path / "single"))
    assert ddp_ck["global_step"] == one["global_step"] == 4
    for k in one["model"]:
        assert torch.allclose(ddp_ck["model"][k], one["model"][k], atol=1e-4, rtol=1e-3), k
    rows, srows = _rows(root / "ddp_deeppoint"), _rows(tmp_path / "single")
    assert [r["epoch"] for r in rows] == [0, 1, 2]
    assert rows[-1]["train"]["total"] == pytest.approx(srows[-1]["train"]["total"], rel=1e-4)

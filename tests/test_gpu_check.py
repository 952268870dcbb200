"""benchmarks/gpu_check.sh in its quick mode: every figure on the CPU, the GPU rows marked absent without CUDA."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[1]


def test_gpu_check_quick_prints_cpu_and_gpu_rows():
    import torch

    pytest.importorskip("mitsuba", reason="the simulator needs Mitsuba")
    env = {**os.environ, "PYTHON": sys.executable,
           "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep)}
    p = subprocess.run(["bash", str(ROOT / "benchmarks/gpu_check.sh"), "--quick"], env=env, capture_output=True,
                       text=True, cwd=ROOT)
    assert p.returncode == 0, p.stderr[-3000:]
    lines = p.stdout.strip().splitlines()
    fig = json.loads(lines[-1])
    cuda = torch.cuda.is_available()
    for part, key in (("sim", "frames_per_s"), ("imaging", "frames_per_s"), ("model", "inference_s_per_patch"),
                      ("model", "train_s_per_step")):
        assert fig[part]["cpu"][key] > 0
        assert (fig[part]["cuda"] is not None) == cuda
    assert fig["sim"]["cpu"]["mitsuba_variant"] == "llvm_ad_mono_polarized"
    table = [ln for ln in lines if ln.startswith(("sim ", "imaging ", "model "))]
    assert len(table) == 4
    if not cuda:
        assert all(ln.split()[-1] == "absent" for ln in table)
    else:
        assert fig["sim"]["gpu_vs_cpu_adc_relative_difference"] < 1e-2

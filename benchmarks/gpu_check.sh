#!/usr/bin/env bash
# CPU and GPU side by side (benchmarks/gpu_check.py): sim frames/s, imaging frames/s, inference s/patch, a
# training step; GPU rows "absent" without a CUDA device. Under 8 minutes on one GPU; --quick for a smoke run.
#   benchmarks/gpu_check.sh [--quick]        PYTHON=... picks the interpreter (default .venv/bin/python)
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-.venv/bin/python}
[ -x "$PY" ] || PY=python3
exec timeout 480 "$PY" benchmarks/gpu_check.py "$@"

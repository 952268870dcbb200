#!/usr/bin/env bash
# One-shot set-up on a fresh machine: .venv, libLLVM for Dr.Jit's CPU backend, editable install.
# Safe to run again: every step is skipped when already done.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3.11}

if [ ! -x .venv/bin/python ]; then
    echo "[setup] creating .venv with $PY"
    "$PY" -m venv .venv
fi

stamp=.venv/.millipcd-installed
# The install (torch, open3d, Mitsuba, ray, rerun: about 3.7 GB in .venv, more while pip unpacks) dies with
# pip's "[Errno 28] No space left on device" halfway through; say so before starting.
need_gb=5
if [ ! -f "$stamp" ]; then
    free_kb=$(df -Pk . | awk 'NR == 2 {print $4}')
    if [ -n "$free_kb" ] && [ "$free_kb" -lt $((need_gb * 1024 * 1024)) ]; then
        echo "[setup] error: $(pwd): $((free_kb / 1024)) MB free, the install needs about ${need_gb} GB (.venv)" >&2
        exit 1
    fi
fi

# Dr.Jit's LLVM backend (Sionna RT on a CPU) needs libLLVM >= 17; LLVM 14/15 crash ("Cannot select: fmaximum").
have_llvm=0
for f in /usr/lib/*-linux-gnu/libLLVM-{17,18,19,20}*.so* /usr/lib/*-linux-gnu/libLLVM.so.{17,18,19,20}* \
         /usr/lib/llvm-{17,18,19,20}/lib/libLLVM*.so*; do
    [ -e "$f" ] && have_llvm=1 && break
done
if [ "$have_llvm" = 0 ]; then
    if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
        echo "[setup] installing libllvm19 (needed by Dr.Jit on CPU)"
        apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libllvm19 >/dev/null
    else
        echo "[setup] WARNING: no libLLVM >= 17 found; run 'sudo apt-get install libllvm19' for the simulator" >&2
    fi
fi

# Headless Chromium for the viewer.html browser tests (tests/millipcd/test_viewer.py skips them without it).
if ! command -v chromium >/dev/null 2>&1; then
    if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
        echo "[setup] installing chromium (headless browser test of viewer.html)"
        apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
    else
        echo "[setup] note: 'sudo apt-get install chromium' enables the viewer's browser tests" >&2
    fi
fi

if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ]; then
    echo "[setup] pip install -e .[dev]"
    .venv/bin/python -m pip install -q --upgrade pip
    # torch first and exactly: its CPU wheel is on local disk; resolving it via another package could
    # pick a CUDA build of several GB.
    .venv/bin/python -m pip install -q torch==2.13.0
    .venv/bin/python -m pip install -q -e ".[dev]"
    touch "$stamp"
fi

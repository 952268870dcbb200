"""End-to-end ``simulate`` of a scan whose poses were never traced on this machine: Dr.Jit keeps compiled kernels
on disk (``$HOME/.drjit``), so a benchmark that repeats the same scan hides any kernel compiled per pose; a new
room or scan pays it. Run it with an empty cache and compare trees back to back:

    HOME=$(mktemp -d) PYTHONPATH=<tree> .venv/bin/python benchmarks/sim_new_poses.py [--seconds 3] [--seed 0]

A 0.4 s warm-up scan with another seed first compiles what every scan shares; then ``small_office`` at
defaults with ``--seed`` is timed. Prints the machine and ends with one JSON line (frames/s wall, frames per
CPU-second, CPU-ms per frame, the tracing thread's and the synthesis' seconds, the 1-minute load).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import machine  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    import scenes
    import sim.simulate as simulate

    print("machine:", json.dumps(machine()))
    with tempfile.TemporaryDirectory() as tmp:
        room = Path(tmp) / "small_office"
        scenes.builtin("small_office").save(room, preview=False)
        simulate.simulate(room, Path(tmp) / "warm.capture.h5", simulate.SimConfig(seconds=0.4, seed=args.seed + 99),
                          progress=False)
        r = simulate.simulate(room, Path(tmp) / "scan.capture.h5",
                              simulate.SimConfig(seconds=args.seconds, seed=args.seed), progress=False)
    fig = {"frames": r["frames"], "frames_per_s": r["frames_per_s"], "frames_per_cpu_s": r["frames_per_cpu_s"],
           "cpu_ms_per_frame": round(1e3 * r["cpu_s"] / r["frames"], 1), "trace_s": r["trace_s"],
           "synth_and_write_s": r["synth_and_write_s"], "load_avg_1min": round(os.getloadavg()[0], 1),
           "drjit_cache": str(Path.home() / ".drjit")}
    print(f"{r['frames']} frames: {r['frames_per_s']} frames/s wall, {r['frames_per_cpu_s']} per CPU-second "
          f"(load {fig['load_avg_1min']})")
    print(json.dumps(fig))


if __name__ == "__main__":
    main()

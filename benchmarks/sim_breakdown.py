"""Where a simulated frame's CPU time goes: each part of ``simulate`` timed on its own thread.

Wraps ``RoomTracer.trace``, ``HiddenScatterers.paths`` / ``image_paths``, ``Synthesizer.clean_frame`` /
``to_adc``, the capture writes and the ground truth's visibility with per-thread CPU clocks
(``time.thread_time``) and runs one ``simulate`` of ``small_office`` at defaults. Prints CPU-ms and wall-ms
per frame of each part and of the whole process (all threads, Dr.Jit's pool included). Runs on any
version of the simulator (it wraps ``CaptureWriter.append`` where ``append_frames`` does not exist), so
``PYTHONPATH=<other checkout>`` gives the figures of another tree. Last line: one JSON object.

    .venv/bin/python benchmarks/sim_breakdown.py [--seconds 3] [--dataset-room INDEX]
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import machine  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--dataset-room", type=int, default=None, metavar="INDEX",
                    help="instead of small_office: style-A room INDEX of `dataset build` at the shipped weights' "
                         "settings (2 loops, 500 frames), --seconds ignored")
    args = ap.parse_args()
    import millipcd.capture as capture
    import scenes
    import sim.fmcw as fmcw
    import sim.hidden as hidden
    import sim.raytrace as raytrace
    import sim.simulate as simulate

    cpu, wall = collections.defaultdict(float), collections.defaultdict(float)

    def wrap(obj, name, label):
        f = getattr(obj, name)

        def timed(*a, **k):
            t, w = time.thread_time(), time.perf_counter()
            try:
                return f(*a, **k)
            finally:
                cpu[label] += time.thread_time() - t
                wall[label] += time.perf_counter() - w
        setattr(obj, name, timed)

    wrap(raytrace.RoomTracer, "trace", "trace")
    wrap(hidden.HiddenScatterers, "paths", "fixed_diffuse_and_hidden")
    wrap(hidden.HiddenScatterers, "image_paths", "image_returns")
    wrap(fmcw.Synthesizer, "clean_frame", "synthesis")
    wrap(fmcw.Synthesizer, "to_adc", "to_adc")
    wrap(capture.CaptureWriter, "append_frames" if hasattr(capture.CaptureWriter, "append_frames") else "append",
         "write")
    wrap(simulate, "visible_ground_truth", "ground_truth")
    print("machine:", json.dumps(machine()))
    with tempfile.TemporaryDirectory() as tmp:
        room = Path(tmp) / "room"
        config = simulate.SimConfig(seconds=args.seconds)
        if args.dataset_room is None:
            scenes.builtin("small_office").save(room, preview=False)
        else:
            from millipcd.patches import PatchConfig
            from millipcd.workflows.dataset import BuildConfig, room_seed, sim_config

            build = BuildConfig(patches_per_room=2, patch=PatchConfig(poses=250), sim={"num_loops": 2})
            config = sim_config(build, room_seed(build.seed, args.dataset_room))
            scenes.generate(config.seed, style=build.style).save(room, preview=False)
        simulate.simulate(room, Path(tmp) / "warm.capture.h5", simulate.SimConfig(seconds=0.4), progress=False)
        cpu.clear()
        wall.clear()
        c0 = time.process_time()
        r = simulate.simulate(room, Path(tmp) / "scan.capture.h5", config, progress=False)
        total = time.process_time() - c0
    n = r["frames"]
    fig = {k: {"cpu_ms_per_frame": round(1e3 * cpu[k] / n, 2), "wall_ms_per_frame": round(1e3 * wall[k] / n, 2)}
           for k in sorted(cpu)}
    for k, v in fig.items():
        print(f"{k:26s} {v['cpu_ms_per_frame']:7.2f} CPU-ms/frame {v['wall_ms_per_frame']:8.2f} wall-ms/frame")
    fig.update({"process_cpu_ms_per_frame": round(1e3 * total / n, 2), "frames_per_s": r["frames_per_s"],
                "frames_per_cpu_s": r["frames_per_cpu_s"], "frames": n, "load_avg_1min": os.getloadavg()[0]})
    print(f"whole process {fig['process_cpu_ms_per_frame']:.2f} CPU-ms/frame; {r['frames_per_s']} frames/s wall, "
          f"{r['frames_per_cpu_s']} per CPU-second (load {fig['load_avg_1min']:.1f})")
    print(json.dumps(fig))


if __name__ == "__main__":
    main()

"""Patches built per hour, by stage (room, simulation, imaging, patches), and with several workers.

Builds ``--rooms`` style-A rooms into a temporary folder with one local process, timing each stage of each
room, and extrapolates to patches per hour for one process (the figure that sizes a study). With
``--workers N`` (N > 1) it then builds the same number of rooms again with ``dataset build``'s N local
processes (``build_dataset``) and reports patches per hour of that whole build, wall clock. ``--shipped``
takes the patch settings of the shipped weights (scripts/train_shipped_weights.sh: 250-frame patches every
125 frames of 10 s scans, 2 loops, 2048 input and 4096 ground-truth points within 5 m).

    .venv/bin/python benchmarks/bench_dataset.py [--rooms 1] [--poses 250] [--patches-per-room 3] [--loops 2]
    .venv/bin/python benchmarks/bench_dataset.py --shipped --rooms 4 --workers 2 [--seed 0]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import machine  # noqa: E402

warnings.filterwarnings("ignore")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rooms", type=int, default=1)
    ap.add_argument("--poses", type=int, default=250)
    ap.add_argument("--patches-per-room", type=int, default=3)
    ap.add_argument("--loops", type=int, default=2)
    ap.add_argument("--stride", type=int, default=None)
    ap.add_argument("--workers", type=int, default=1, help="also build --rooms rooms with this many processes")
    ap.add_argument("--shipped", action="store_true", help="the shipped weights' patch settings")
    ap.add_argument("--skip-stages", action="store_true", help="only the --workers build")
    ap.add_argument("--seed", type=int, default=0, help="seed of the rooms (BuildConfig.seed): rooms not built before "
                    "on this machine also have none of their kernels in Dr.Jit's on-disk cache")
    args = ap.parse_args()
    patch_kw = {"poses": args.poses}
    if args.shipped:
        args.poses, args.patches_per_room, args.loops = 250, 2, 2
        patch_kw = {"poses": 250, "stride": 125, "input_points": 2048, "output_points": 4096, "max_range": 5.0,
                    "input_max_range": 5.0}
    elif args.stride:
        patch_kw["stride"] = args.stride
    import scenes
    from millipcd.capture import Capture
    from millipcd.imaging import image_capture
    from millipcd.patches import PatchConfig, make_patches
    from millipcd.workflows.dataset import BuildConfig, build_dataset, room_seed, sim_config
    from sim.simulate import simulate

    import torch

    print("machine:", json.dumps(machine()))
    torch.set_num_threads(1)   # as each of dataset build's worker processes runs (one room per core)
    cfg = BuildConfig(rooms=args.rooms, patch=PatchConfig(**patch_kw), patches_per_room=args.patches_per_room,
                      sim={"num_loops": args.loops}, seed=args.seed)
    totals = {"room_s": 0.0, "simulate_s": 0.0, "imaging_s": 0.0, "patches_s": 0.0}
    cpu = dict.fromkeys(totals, 0.0)   # process CPU seconds (all threads) of each stage: less load-sensitive
    n_patches = frames = 0
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(0 if args.skip_stages else args.rooms):
            seed = room_seed(cfg.seed, i)
            t0, c0 = time.perf_counter(), time.process_time()
            room_dir = Path(tmp) / f"room{i}"
            scenes.generate(seed, style="A").save(room_dir, preview=False)
            t1, c1 = time.perf_counter(), time.process_time()
            cap_path = Path(tmp) / f"room{i}.capture.h5"
            simulate(room_dir, cap_path, sim_config(cfg, seed), progress=False)
            t2, c2 = time.perf_counter(), time.process_time()
            room = scenes.load(room_dir)
            with Capture(cap_path) as cap:
                coarse = image_capture(cap, progress=False)
                t3, c3 = time.perf_counter(), time.process_time()
                gt = cap.ground_truth
                patches = list(make_patches(coarse, cap.world_T_radar, gt,
                                            lambda P: scenes.visible_points(room, P, points=gt), cfg.patch, seed))
                frames += cap.num_frames
            t4, c4 = time.perf_counter(), time.process_time()
            n_patches += len(patches)
            for k, v, c in zip(totals, (t1 - t0, t2 - t1, t3 - t2, t4 - t3), (c1 - c0, c2 - c1, c3 - c2, c4 - c3)):
                totals[k] += v
                cpu[k] += c
        fig = {"rooms": args.rooms, "settings": {**patch_kw, "patches_per_room": args.patches_per_room,
                                                 "loops": args.loops}}
        wall = sum(totals.values())
        if wall > 0:
            fig["patches_per_cpu_hour"] = round(3600 * n_patches / max(sum(cpu.values()), 1e-9), 1)
            fig.update({**{k: round(v, 1) for k, v in totals.items()},
                        **{f"cpu_{k}": round(v, 1) for k, v in cpu.items()}, "frames": frames, "patches": n_patches,
                        "simulated_frames_per_s": round(frames / totals["simulate_s"], 2),
                        "patches_per_hour_one_process": round(3600 * n_patches / wall, 1)})
            for k, v in totals.items():
                print(f"{k:12s} {v:8.1f} s wall ({100 * v / wall:4.1f} %), {cpu[k]:8.1f} CPU-s "
                      f"({100 * cpu[k] / max(sum(cpu.values()), 1e-9):4.1f} %)")
            print(f"{n_patches} patches from {frames} frames: {fig['patches_per_hour_one_process']} patches/hour "
                  "per process, "
                  f"{fig['patches_per_cpu_hour']} per CPU-hour (load {os.getloadavg()[0]:.1f})")
        if args.workers > 1:
            t0 = time.perf_counter()
            m = build_dataset(Path(tmp) / "build", cfg, workers=args.workers, progress=False)
            wall = time.perf_counter() - t0
            fig.update({"workers": args.workers, "build_wall_s": round(wall, 1), "build_patches": len(m["patches"]),
                        "patches_per_hour": round(3600 * len(m["patches"]) / wall, 1), "build_errors": m["_errors"]})
            print(f"dataset build, {args.workers} workers: {len(m['patches'])} patches from {args.rooms} rooms in "
                  f"{wall:.1f} s = {fig['patches_per_hour']} patches/hour (load {os.getloadavg()[0]:.1f})")
    print(json.dumps(fig))


if __name__ == "__main__":
    main()

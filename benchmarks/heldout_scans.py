"""Reconstruction quality on whole scans of rooms that no dataset used: the figure the network is judged by.

For each room (generated with seeds no dataset build uses, both styles, and the built-ins) it simulates a
handheld scan (cached under ``--out``), images it, and reconstructs it with each checkpoint exactly as
``millipcd reconstruct`` does at its defaults. Every cloud is scored against the ground truth the scan could
see within 5 m of a radar position (as the demo does); the coarse cloud is gated to the same 5 m of the
radar positions (the ungated one is listed too). Prints a table and ends with one JSON line; writes
``OUT/results.json`` and per room ``OUT/<room>/compare.png`` (ground truth, coarse, each checkpoint's cloud).

    .venv/bin/python benchmarks/heldout_scans.py [--checkpoint C ...] [--out runs/heldout] [--seconds 12]
        [--rooms A:90001 B:90001 small_office ...]
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import machine  # noqa: E402

warnings.filterwarnings("ignore")
ROOMS = ["A:90001", "A:90002", "B:90001", "B:90002", "small_office", "corridor", "l_shaped_lab",
         "cabinet_behind_drywall"]
GT_RANGE = 5.0   # [m] as PatchConfig.max_range, the range the shipped weights were trained for


def room_scan(out: Path, spec: str, seconds: float, seed: int):
    """(room, capture path) of room ``spec`` ("A:SEED", "B:SEED" or a built-in name), simulated if needed."""
    import scenes
    from millipcd.capture import Capture
    from sim.simulate import SimConfig, simulate

    name = spec.replace(":", "_")
    room_dir, scan = out / name / "room", out / name / "scan.capture.h5"
    if not (room_dir / "room.json").exists():
        style, _, s = spec.partition(":")
        room = scenes.generate(int(s), style=style) if s else scenes.builtin(spec)
        room.save(room_dir, preview=False)
    cfg = SimConfig(seconds=seconds, seed=seed, num_loops=2)   # as the training data
    done = False
    if scan.exists():
        try:
            with Capture(scan) as c:
                done = c.num_frames == int(round(seconds * cfg.fps))
        except ValueError:
            pass
    if not done:
        simulate(room_dir, scan, cfg, resume=scan.exists(), progress=False)
    return scenes.load(room_dir), scan


def _label(name: str) -> str:
    """A short name for a cloud: "coarse", or a checkpoint's folder/file."""
    p = Path(name)
    return name if p.suffix != ".pt" else f"{p.parent.name}/{p.name}"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", nargs="+", default=None, help="checkpoints (default: the shipped weights)")
    ap.add_argument("--out", default="runs/heldout")
    ap.add_argument("--seconds", type=float, default=12.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--rooms", nargs="+", default=ROOMS)
    args = ap.parse_args()
    import scenes
    from millipcd.capture import Capture
    from millipcd.imaging import image_capture
    from millipcd.metrics import cloud_metrics, gate_to_range
    from millipcd.model import load_checkpoint
    from millipcd.reconstruct import reconstruct_capture
    from millipcd.viz import render_clouds
    from millipcd.weights import default_checkpoint, patch_settings

    print("machine:", json.dumps(machine()))
    ckpts = [Path(c) for c in (args.checkpoint or [default_checkpoint()])]
    models = [(c, *load_checkpoint(c)[:1], patch_settings(c)) for c in ckpts]
    out = Path(args.out)
    results = {}
    for spec in args.rooms:
        room, scan = room_scan(out, spec, args.seconds, args.seed)
        with Capture(scan) as cap:
            gt = cap.ground_truth[scenes.visible_points(room, cap.world_T_radar, max_range=GT_RANGE,
                                                        points=cap.ground_truth)]
            positions = cap.world_T_radar[:, :3, 3]
            coarse = image_capture(cap, mode="frame", progress=False)
            gated = coarse.xyz[gate_to_range(coarse.xyz, positions, GT_RANGE)]
            row = {"coarse": cloud_metrics(gated, gt), "coarse_ungated": cloud_metrics(coarse.xyz, gt)}
            clouds = {"ground truth": gt, "coarse (gated)": gated}
            for ckpt, model, settings in models:   # as `millipcd reconstruct` at its defaults
                dense, _ = reconstruct_capture(cap, model, poses=settings["poses"], seed=args.seed, progress=False,
                                               input_max_range=settings["input_max_range"], coarse=coarse)
                row[str(ckpt)] = cloud_metrics(dense.xyz, gt)
                clouds[_label(str(ckpt))] = dense.xyz
        results[spec] = row
        render_clouds(clouds, out / spec.replace(":", "_") / "compare.png", trajectory=positions,
                      title=f"{spec}: " + ", ".join(f"{_label(k)} F@0.2 {v['f_0.2']:.2f}" for k, v in row.items()
                                                    if k != "coarse_ungated"))
        line = "  ".join(f"{k[-28:]}: P {v['precision_0.2']:.2f} R {v['recall_0.2']:.2f} F {v['f_0.2']:.2f} "
                         f"L1 {v['l1_chamfer']}" for k, v in row.items())
        print(f"{spec:24s} {line}", flush=True)
    names = ["coarse"] + [str(c) for c in ckpts]
    summary = {n: {k: float(np.median([results[r][n][k] for r in results if results[r][n][k] is not None]))
                   for k in ("precision_0.2", "recall_0.2", "f_0.2", "l1_chamfer", "emd")} for n in names}
    print("\n| room | cloud | points | P@0.2 | R@0.2 | F@0.2 | F@0.1 | F@0.3 | L1-ChD | EMD |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r, row in results.items():
        for n, v in row.items():
            print(f"| {r} | {_label(n)} | {v['points']} | {v['precision_0.2']:.2f} | {v['recall_0.2']:.2f} | "
                  f"{v['f_0.2']:.2f} | {v['f_0.1']:.2f} | {v['f_0.3']:.2f} | {v['l1_chamfer']} | {v['emd']} |")
    for n in names[1:]:
        ratio = [results[r][n]["f_0.2"] / max(results[r]["coarse"]["f_0.2"], 1e-9) for r in results]
        dp = [results[r][n]["precision_0.2"] - results[r]["coarse"]["precision_0.2"] for r in results]
        summary[n]["median_f_ratio"] = float(np.median(ratio))
        summary[n]["min_precision_gain"] = float(np.min(dp))
        print(f"{_label(n)}: median F@0.2 / coarse {np.median(ratio):.2f}, precision - coarse min {np.min(dp):+.2f}")
    (out / "results.json").write_text(json.dumps({"rooms": results, "summary": summary}, indent=1))
    print(json.dumps({"heldout": summary}))


if __name__ == "__main__":
    main()

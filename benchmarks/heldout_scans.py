"""Reconstruction quality on whole scans of rooms that no dataset used: the figure the network is judged by.

For each room (generated with seeds no dataset build uses, both styles, and the built-ins) it simulates a
handheld scan (cached under ``--out``), images it, and reconstructs it with each checkpoint exactly as
``millipcd reconstruct`` does at its defaults, then adds the layout stage (:mod:`millipcd.layout`: floor and
ceiling planes) to each network cloud, from the radar's cues alone and with a known floor height (the
room's floor, z = 0, standing in for a phone's AR floor plane). Every cloud is scored against the ground
truth the scan could see within 5 m of a radar position (as the demo does); the coarse cloud is gated to
the same 5 m of the radar positions (the ungated one is listed too). Recall is split into floor (the
lowest 10 cm of the ground truth), ceiling (its top 10 cm) and the rest. Prints a table and ends with one
JSON line; writes ``OUT/results.json``, per room ``OUT/<room>/compare.png`` and ``OUT/<room>/clouds.npz``
(ground truth, coarse cloud, poses and each checkpoint's network cloud, keyed by the checkpoint's hash: a
rerun with the same weights rescores the saved clouds instead of reconstructing again).

    .venv/bin/python benchmarks/heldout_scans.py [--checkpoint C ...] [--out runs/heldout] [--seconds 12]
        [--rooms A:90001 B:90001 small_office ...] [--no-layout] [--height-range LO HI]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import warnings
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import machine  # noqa: E402

warnings.filterwarnings("ignore")
ROOMS = ["A:90001", "A:90002", "A:90003", "A:90004", "B:90001", "B:90002", "B:90003", "B:90004",
         "small_office", "corridor", "l_shaped_lab", "cabinet_behind_drywall", "grid_scan_office"]
GT_RANGE = 5.0   # [m] as PatchConfig.max_range, the range the shipped weights were trained for
SLAB = 0.10      # [m] floor / ceiling share of the ground truth: its lowest / top 10 cm
KNOWN_FLOOR = 0.0   # [m] every scene's floor is z = 0: the stand-in for a phone's AR floor plane


def room_scan(out: Path, spec: str, seconds: float, seed: int, height_range=None):
    """(room, capture path) of room ``spec`` ("A:SEED", "B:SEED" or a built-in name), simulated if needed;
    ``height_range`` (lowest, highest) [m]: the radar's height band (default the simulator's)."""
    import scenes
    from millipcd.capture import Capture
    from sim.simulate import SimConfig, simulate
    from sim.trajectory import HandheldStyle

    name = spec.replace(":", "_")
    room_dir, scan = out / name / "room", out / name / "scan.capture.h5"
    if not (room_dir / "room.json").exists():
        style, _, s = spec.partition(":")
        room = scenes.generate(int(s), style=style) if s else scenes.builtin(spec)
        room.save(room_dir, preview=False)
    style = HandheldStyle() if height_range is None else HandheldStyle(height_range=tuple(height_range))
    cfg = SimConfig(seconds=seconds, seed=seed, num_loops=2, style=style)   # as the training data
    done = False
    if scan.exists():
        try:
            with Capture(scan) as c:
                done = c.num_frames == int(round(seconds * cfg.fps))
                made_with = (c.provenance or {}).get("config")
        except ValueError:
            made_with = None
        if made_with is not None and made_with != json.loads(json.dumps(cfg.to_dict())):
            raise SystemExit(f"{scan}: simulated with other settings than these (e.g. --height-range, --seconds or "
                             f"a simulator change); use another --out")
    if not done:
        simulate(room_dir, scan, cfg, resume=scan.exists(), progress=False)
    return scenes.load(room_dir), scan


def _label(name: str) -> str:
    """A short name for a cloud: "coarse", or a checkpoint's folder/file (and its variant)."""
    base, _, variant = name.partition("+")
    p = Path(base)
    short = base if p.suffix != ".pt" else f"{p.parent.name}/{p.name}"
    return short + (f"+{variant}" if variant else "")


def _digest(path: Path, even: float | None = None, cull: bool = False) -> str:
    """The weights' hash and the fusion settings (``even``, ``cull``: ``reconstruct --even``,
    ``--cull-occluded``): a cached cloud is the one reconstruct makes with them."""
    from dataclasses import asdict

    from millipcd.reconstruct import CullConfig, FuseConfig

    fuse = json.dumps(asdict(FuseConfig()), sort_keys=True) + ("" if even is None else f" even {even}")
    fuse += f" cull {json.dumps(asdict(CullConfig()), sort_keys=True)}" if cull else ""
    return hashlib.sha1(path.read_bytes() + fuse.encode()).hexdigest()[:12]


def room_clouds(out: Path, spec: str, models, args) -> dict:
    """The clouds of one room as arrays (cached in ``OUT/<room>/clouds.npz``): ``gt`` float32 [G, 3],
    ``coarse`` float32 [C, 3] (ungated), ``positions`` float64 [F, 3], ``poses`` float64 [F', 4, 4] (every
    LayoutConfig.pose_step-th frame), ``dense_<digest>`` float32 [N, 3] per checkpoint [m, world frame]."""
    cache = out / spec.replace(":", "_") / "clouds.npz"
    clouds = dict(np.load(cache)) if cache.exists() else {}
    todo = [(c, m, s) for c, m, s in models if f"dense_{_digest(c, args.even, args.cull)}" not in clouds]
    if clouds and not todo:
        return clouds
    import scenes
    from millipcd.capture import Capture
    from millipcd.imaging import image_capture
    from millipcd.layout import LayoutConfig
    from millipcd.reconstruct import CullConfig, reconstruct_capture

    room, scan = room_scan(out, spec, args.seconds, args.seed, args.height_range)
    with Capture(scan) as cap:
        if "gt" not in clouds:
            clouds["gt"] = cap.ground_truth[scenes.visible_points(room, cap.world_T_radar, max_range=GT_RANGE,
                                                                  points=cap.ground_truth)].astype(np.float32)
        clouds["positions"] = cap.world_T_radar[:, :3, 3]
        clouds["poses"] = cap.world_T_radar[::LayoutConfig().pose_step]
        coarse = image_capture(cap, mode="frame", progress=False)
        clouds["coarse"] = coarse.xyz
        for ckpt, model, settings in todo:   # as `millipcd reconstruct` at its defaults, without the layout
            dense, _ = reconstruct_capture(cap, model, poses=settings["poses"], seed=args.seed, progress=False,
                                           input_max_range=settings["input_max_range"], coarse=coarse,
                                           layout=False, even=args.even, cull=CullConfig() if args.cull else None)
            clouds[f"dense_{_digest(ckpt, args.even, args.cull)}"] = dense.xyz
    np.savez_compressed(cache, **clouds)
    return clouds


def score(xyz, gt) -> dict:
    """cloud_metrics plus recall at 0.2 m of the floor (lowest SLAB of ``gt``), the ceiling (top SLAB)
    and the rest of the ground truth."""
    from millipcd.metrics import cloud_metrics

    row = cloud_metrics(xyz, gt)
    z = gt[:, 2]
    floor, ceiling = z <= z.min() + SLAB, z >= z.max() - SLAB
    hit = (cKDTree(xyz).query(gt, distance_upper_bound=0.2)[0] <= 0.2) if len(xyz) else np.zeros(len(gt), bool)
    for k, m in (("floor", floor), ("ceiling", ceiling), ("rest", ~floor & ~ceiling)):
        row[f"recall_{k}"] = round(float(hit[m].mean()), 4) if m.any() else None
    return row


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", nargs="+", default=None, help="checkpoints (default: the shipped weights)")
    ap.add_argument("--out", default="runs/heldout")
    ap.add_argument("--seconds", type=float, default=12.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--rooms", nargs="+", default=ROOMS)
    ap.add_argument("--height-range", nargs=2, type=float, default=None, metavar="M",
                    help="the radar's height band [m] of the simulated walks (default the simulator's, 1.0-1.6; "
                         "e.g. 0.5 0.8 for a radar held low or on a tripod); use its own --out")
    ap.add_argument("--even", type=float, default=None, metavar="CELL",
                    help="reconstruct --even CELL: the network clouds at an even density (named CKPT+evenCELL)")
    ap.add_argument("--cull", action="store_true",
                    help="reconstruct --cull-occluded: the network clouds without what they hide (named CKPT+cull)")
    ap.add_argument("--no-layout", action="store_true", help="score the network clouds without the layout stage only")
    args = ap.parse_args()
    from millipcd.layout import LayoutConfig, add_layout
    from millipcd.metrics import gate_to_range
    from millipcd.model import load_checkpoint
    from millipcd.viz import render_clouds
    from millipcd.weights import default_checkpoint, patch_settings

    print("machine:", json.dumps(machine()))
    ckpts = [Path(c) for c in (args.checkpoint or [default_checkpoint()])]
    models = [(c, *load_checkpoint(c)[:1], patch_settings(c)) for c in ckpts]
    out = Path(args.out)
    results, layouts = {}, {}
    for spec in args.rooms:
        c = room_clouds(out, spec, models, args)
        gt, positions = c["gt"], c["positions"]
        gated = c["coarse"][gate_to_range(c["coarse"], positions, GT_RANGE)]
        row = {"coarse": score(gated, gt), "coarse_ungated": score(c["coarse"], gt)}
        shown = {"ground truth": gt, "coarse (gated)": gated}
        for ckpt in ckpts:
            dense = c[f"dense_{_digest(ckpt, args.even, args.cull)}"]
            ckpt = str(ckpt) + ("" if args.even is None else f"+even{args.even:g}") + ("+cull" if args.cull else "")
            row[ckpt] = score(dense, gt)
            shown[_label(ckpt)] = dense
            if args.no_layout:
                continue
            for variant, floor in (("layout", None), ("layout+floor", KNOWN_FLOOR)):
                # the saved poses are already every pose_step-th, the ones reconstruct's layout stage uses
                xyz, info = add_layout(dense, c["coarse"], c["poses"], floor_height=floor,
                                       cfg=LayoutConfig(pose_step=1))
                row[f"{ckpt}+{variant}"] = score(xyz, gt)
                layouts[f"{spec} {variant}"] = info
                if variant == "layout":
                    shown[_label(f"{ckpt}+{variant}")] = xyz
            print(f"  {spec} layout: {layouts[f'{spec} layout']}", flush=True)
        results[spec] = row
        render_clouds(shown, out / spec.replace(":", "_") / "compare.png", trajectory=positions,
                      title=f"{spec}: " + ", ".join(f"{_label(k)} F@0.2 {v['f_0.2']:.2f}" for k, v in row.items()
                                                    if k != "coarse_ungated"))
        line = "  ".join(f"{_label(k)[-24:]}: P {v['precision_0.2']:.2f} R {v['recall_0.2']:.2f} F {v['f_0.2']:.2f} "
                         f"L1 {v['l1_chamfer']}" for k, v in row.items() if k != "coarse_ungated")
        print(f"{spec:24s} {line}", flush=True)
    names = [n for n in next(iter(results.values())) if n != "coarse_ungated"]
    keys = ("precision_0.2", "recall_0.2", "f_0.2", "l1_chamfer", "emd", "recall_floor", "recall_ceiling",
            "recall_rest")
    summary = {n: {k: float(np.median([results[r][n][k] for r in results if results[r][n][k] is not None]))
                   for k in keys} for n in names}
    print("\n| room | cloud | points | P@0.2 | R@0.2 | F@0.2 | R floor | R ceiling | R rest | L1-ChD | EMD |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    fmt = lambda v: "-" if v is None else f"{v:.2f}"   # noqa: E731
    for r, row in results.items():
        for n, v in row.items():
            print(f"| {r} | {_label(n)} | {v['points']} | {v['precision_0.2']:.2f} | {v['recall_0.2']:.2f} | "
                  f"{v['f_0.2']:.2f} | {fmt(v['recall_floor'])} | {fmt(v['recall_ceiling'])} | "
                  f"{fmt(v['recall_rest'])} | {v['l1_chamfer']} | {v['emd']} |")
    print(f"\n| median of {len(results)} rooms | P@0.2 | R@0.2 | F@0.2 | R floor | R ceiling | R rest | L1-ChD | EMD |"
          "\n|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for n in names:
        s = summary[n]
        print(f"| {_label(n)} | " + " | ".join(f"{s[k]:.3f}" if k in ("l1_chamfer", "emd") else f"{s[k]:.2f}"
                                             for k in ("precision_0.2", "recall_0.2", "f_0.2", "recall_floor",
                                                       "recall_ceiling", "recall_rest", "l1_chamfer", "emd")) + " |")
    for n in names[1:]:
        ratio = [results[r][n]["f_0.2"] / max(results[r]["coarse"]["f_0.2"], 1e-9) for r in results]
        dp = [results[r][n]["precision_0.2"] - results[r]["coarse"]["precision_0.2"] for r in results]
        worse = [r for r in results if (results[r][n]["l1_chamfer"] or np.inf) > results[r]["coarse"]["l1_chamfer"]]
        summary[n].update(median_f_ratio=float(np.median(ratio)), min_precision_gain=float(np.min(dp)),
                          l1_worse_than_coarse=worse)
        print(f"{_label(n)}: median F@0.2 / coarse {np.median(ratio):.2f}, precision - coarse min {np.min(dp):+.2f}, "
              f"L1-ChD worse than coarse on {len(worse)}: {' '.join(worse) or '-'}")
    (out / "results.json").write_text(json.dumps({"rooms": results, "summary": summary, "layout": layouts},
                                                 indent=1))
    print(json.dumps({"heldout": summary}))


if __name__ == "__main__":
    main()

"""Fine-tuning on half the real grid's aperture, scored on the other half.

The grid recording (``iwr6843isk_sar_grid_zhuoming34``: 3 stops x 64 vertical positions at lambda/2) is split
into its lower and upper vertical halves (positions 0..S/2-1 and S/2..S-1 of every stop): each half keeps all
three stops, so both halves have the same horizontal aperture and the same number of positions, and their
centres lie S/2 * 2.42 mm apart (77 mm for the full grid), the largest separation two equal halves can have.
Each half becomes a capture with the depth camera's cloud as its ground truth (the one depth image of the
recording, cropped to the radar's view as ``millipcd hw grid-scan`` does: both halves see the same office and
are scored against the same points). The network takes each half as ``hw grid-scan`` feeds it the whole grid
(``millipcd.workflows.real_grid.network_capture``, one code path): pairs of vertically adjacent positions as
one frame of a two-row array (``hardware.grid.stack_rows``; the recording's TX1 + TX3 give a single position no
elevation aperture), 48 frames per half of the full grid. That input is cut into patches
(``dataset_from_captures``), imaged for the coarse cloud and reconstructed. For each direction
(lower -> upper, upper -> lower) the checkpoint (default: the shipped weights) is fine-tuned on the training
half's patches (``train --init``) and ``reconstruct`` runs on the other half; its dense cloud, the shipped
weights' and the half's coarse cloud (per-position detections, the network's input) are scored against the
depth cloud inside the camera's view (P/R/F at 0.2 m, L1-Chamfer: ``millipcd.metrics.cloud_metrics``
and ``millipcd.workflows.real_grid.crop``, as in metrics.json). Every network runs at its own patch settings, as
``millipcd reconstruct`` would: the shipped weights on one patch of the whole half, a fine-tuned checkpoint on
patches of ``--patch-poses`` frames (what it was trained on), fused; and, to tell the fine-tune from the patching,
the shipped weights on those same patches ("shipped, fine-tune's patches").

    nice -n 10 .venv/bin/python benchmarks/finetune_real_grid.py --out runs/ft_real
    nice -n 10 .venv/bin/python benchmarks/finetune_real_grid.py --out runs/ft_real --capture scan.capture.h5
    ... --checkpoint PATH        # other weights; --positions 3x16 --patch-poses 6 for a quick run

Prints a table and the machine and ends with one JSON line. Deterministic given ``--seed`` (single-threaded
torch reductions aside: the JSON records the thread count).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import machine  # noqa: E402

HALVES = ("lower", "upper")


def import_grid(recording: Path, out: Path, positions: str | None) -> Path:
    """``millipcd hw import-grid`` of the recording's sardata (``positions``: HxS, the centre of the grid)."""
    from millipcd.cli.main import main as cli

    cap = out / "scan.capture.h5"
    if not cap.is_file():
        rc = cli(["hw", "import-grid", str(recording / "sardata"), "-o", str(cap)]
                 + (["--positions", positions] if positions else []))
        if rc != 0:
            raise SystemExit(f"hw import-grid {recording / 'sardata'}: exit {rc}")
    return cap


def depth_cloud(recording: Path) -> np.ndarray:
    """float64 [M, 3] the depth image as points (radar frame of the array centre, stated zero camera offset),
    cropped to the radar's view and one point per 2 cm: ``hw grid-scan``'s depth.ply."""
    from millipcd.workflows.real_grid import crop, depth_points, voxel_downsample

    raw, _ = depth_points(recording)
    return voxel_downsample(crop(raw))


def split_halves(capture: Path, depth: np.ndarray, out: Path) -> dict[str, Path]:
    """Write ``out/{lower,upper}.capture.h5``: the capture's frames at vertical positions below / above the
    middle of every stop (frames stop by stop, bottom to top), each with ``depth`` [M, 3] as ground truth."""
    from millipcd.capture import Capture, CaptureWriter

    paths = {h: out / f"{h}.capture.h5" for h in HALVES}
    with Capture(capture) as cap:
        grid = cap.provenance["grid"]
        n_h, n_s = int(grid["stops"]), int(grid["positions_per_stop"])
        if n_h * n_s != cap.num_frames or n_s < 4:
            raise SystemExit(f"{capture}: {cap.num_frames} frames, not a {n_h} x {n_s} grid with >= 4 positions")
        v = np.tile(np.arange(n_s), n_h)
        for h, sel in zip(HALVES, (v < n_s // 2, v >= n_s // 2)):
            if paths[h].is_file():
                continue
            idx = np.flatnonzero(sel)
            # a half is itself a grid (n_h stops x n_s/2 positions): the sweep splits it again into quarters
            prov = {**cap.provenance, "grid": {**grid, "positions_per_stop": n_s // 2},
                    "half": {"name": h, "of": str(capture), "frames": idx.tolist(),
                             "vertical_positions": [int(v[idx].min()), int(v[idx].max())]}}
            with CaptureWriter(paths[h], radar=cap.radar, source=cap.source, provenance=prov, overwrite=True) as w:
                w.append_frames(cap.adc[idx], cap.t[idx], cap.world_T_radar[idx])
                w.set_ground_truth(depth.astype(np.float32))
    return paths


def patches(half: Path, out: Path, poses: int, stride: int, n_in: int, n_out: int, seed: int) -> Path:
    """A patch dataset of one half capture (every patch in the train split)."""
    from millipcd.patches import PatchConfig
    from millipcd.workflows.dataset import dataset_from_captures

    if not (out / "dataset.json").is_file():
        cfg = PatchConfig(poses=poses, stride=stride, input_points=n_in, output_points=n_out, min_input_points=16,
                          input_max_range=5.0, max_range=5.0)
        dataset_from_captures([half], out, cfg, seed=seed, progress=False)
    return out


def fine_tune(data: Path, run: Path, init: Path, epochs: int, lr: float, batch_size: int, seed: int,
              freeze: tuple, progress: bool) -> dict:
    """``train --init``: the run's last.pt, its per-epoch training losses and its fit of the (unaugmented)
    training patches before and after (metrics.jsonl)."""
    from millipcd.train import train

    if not (run / "last.pt").is_file():
        train(data.resolve(), run, preset="surface", epochs=epochs, batch_size=batch_size, lr=lr, init=init,
              freeze=freeze, val_every=epochs, seed=seed, progress=progress)
    rows = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    fit = [r for r in rows if "train_l1_chamfer" in r]
    epochs = [r["train"] for r in rows if "train" in r]
    # train_chamfer: the loss's two one-sided Chamfer terms (precision + coverage), which a fine-tune with
    # the score head frozen trains
    return {"last": run / "last.pt", "train_loss": [round(t["total"], 5) for t in epochs],
            "train_chamfer": [round(t["precision"] + t["coverage"], 5) for t in epochs],
            "fit_before": {k: round(fit[0][f"train_{k}"], 4) for k in ("l1_chamfer", "f")},
            "fit_after": {k: round(fit[-1][f"train_{k}"], 4) for k in ("l1_chamfer", "f")}}


def run_tag(checkpoint: Path, epochs: int, lr: float, batch_size: int, seed: int, freeze: tuple) -> str:
    """The run folder's name: one per checkpoint and setting, so a sweep in one --out reuses the patches."""
    return f"{checkpoint.stem}_e{epochs}_lr{lr:g}_b{batch_size}_s{seed}" + "".join(f"_freeze-{f}" for f in freeze)


def dense(checkpoint: Path, half: Path, coarse, seed: int, poses: int | None = None, threshold: float | None = None,
          keep_coarse_beyond: float | None = 0.5, cull=None) -> np.ndarray:
    """float32 [N, 3] ``reconstruct`` of a network input capture ``half`` with a checkpoint at its own patch
    settings and ``reconstruct``'s defaults but for the named ones (``poses``: frames per patch instead of the
    checkpoint's; ``threshold``: every child's keep threshold, as ``reconstruct --keep-threshold``;
    ``keep_coarse_beyond``: as ``FuseConfig``'s, None for ``--network-only``; ``cull``: a ``CullConfig`` for
    ``--cull-occluded``)."""
    from millipcd.capture import Capture
    from millipcd.reconstruct import FuseConfig, reconstruct_with_checkpoint

    with Capture(half) as cap:
        cloud, _ = reconstruct_with_checkpoint(cap, checkpoint, poses=poses or None, keep_threshold=threshold, seed=seed,
                                               progress=False, coarse=coarse,
                                               fuse=FuseConfig(keep_coarse_beyond=keep_coarse_beyond), cull=cull)
    return cloud.xyz


def cloud_scores(xyz, gt) -> dict:
    """points, precision / recall / F at 0.2 m and L1-Chamfer [m] of ``xyz`` [N, 3] against ``gt`` [M, 3]
    (``millipcd.metrics.cloud_metrics`` without the EMD)."""
    from millipcd.metrics import cloud_metrics

    m = cloud_metrics(xyz, gt, with_emd=False)
    return {"points": m["points"], "precision": m["precision_0.2"], "recall": m["recall_0.2"], "f": m["f_0.2"],
            "l1_chamfer": m["l1_chamfer"]}


def run(out: Path, capture: Path | None, recording: Path, checkpoint: Path, positions: str | None, epochs: int,
        lr: float, patch_poses: int, batch_size: int, seed: int, freeze: tuple, progress: bool) -> dict:
    import torch

    from millipcd.capture import Capture
    from millipcd.imaging import image_capture
    from millipcd.model.checkpoint import read_checkpoint
    from millipcd.weights import patch_settings
    from millipcd.workflows.real_grid import crop, network_capture

    torch.manual_seed(seed)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    capture = capture or import_grid(recording, out, positions)
    depth = depth_cloud(recording)
    positions = split_halves(capture, depth, out)
    # the network's input of each half, as hw grid-scan makes it of the whole grid
    halves, stacking = {}, {}
    for h, path in positions.items():
        halves[h], stacking[h] = network_capture(path, out / f"{h}.rows.capture.h5")
    state = read_checkpoint(checkpoint)
    n_in, n_out = state["model_config"]["input_points"], (state.get("dataset") or {}).get("output_points") or 4096
    coarse, data = {}, {}
    for h, path in halves.items():
        with Capture(path) as cap:
            coarse[h] = image_capture(cap, mode="frame", progress=False)
            poses = min(patch_poses, cap.num_frames)
        data[h] = patches(path, out / f"data_{h}", poses, max(1, poses // 2), n_in, n_out, seed)
    tag = run_tag(checkpoint, epochs, lr, batch_size, seed, freeze)
    folds = []
    for train_half, test_half in (HALVES, HALVES[::-1]):
        ft = fine_tune(data[train_half], out / f"finetune_{train_half}_{tag}", checkpoint, epochs, lr, batch_size, seed,
                       freeze, progress)
        scores = {"coarse": cloud_scores(crop(coarse[test_half].xyz), depth),
                  "shipped": cloud_scores(crop(dense(checkpoint, halves[test_half], coarse[test_half], seed)), depth),
                  "shipped_patches": cloud_scores(crop(dense(checkpoint, halves[test_half], coarse[test_half], seed,
                                                             poses=patch_settings(ft["last"])["poses"])), depth),
                  "finetuned": cloud_scores(crop(dense(ft["last"], halves[test_half], coarse[test_half], seed)),
                                            depth)}
        manifest = json.loads((data[train_half] / "dataset.json").read_text())
        folds.append({"train": train_half, "test": test_half, "train_patches": len(manifest["patches"]),
                      "scores": {k: {f: v[f] for f in ("points", "precision", "recall", "f", "l1_chamfer")}
                                 for k, v in scores.items()},
                      **{k: v for k, v in ft.items() if k != "last"}})
    with Capture(positions["lower"]) as cap, Capture(halves["lower"]) as rows:
        frames_per_half, network_frames = cap.num_frames, rows.num_frames
    return {"checkpoint": str(checkpoint), "capture": str(capture), "depth_points": int(len(depth)),
            "frames_per_half": frames_per_half, "network_frames_per_half": network_frames,
            "stacked_rows": stacking["lower"]["stacked_rows"], "settings": {"epochs": epochs, "lr": lr, "patch_poses": patch_poses,
                                                             "batch_size": batch_size, "seed": seed,
                                                             "freeze": list(freeze)},
            "folds": folds, "wall_s": round(time.time() - t0, 1)}


def sweep(out: Path, capture: Path | None, recording: Path, checkpoint: Path, positions: str | None, epochs: int,
          lrs, patch_poses: int, batch_size: int, seed: int, freeze: tuple, progress: bool) -> dict:
    """Pick the fine-tune's learning rate and epochs inside the lower half only: its lower quarter's patches
    train, its upper quarter's validate (patch F@0.2 m against the depth cloud, every epoch, as ``train``
    selects its best.pt); the best (lr, epoch) by that F, and every curve."""
    from millipcd.capture import Capture
    from millipcd.model.checkpoint import read_checkpoint
    from millipcd.patches import PatchConfig
    from millipcd.train import train
    from millipcd.workflows.dataset import dataset_from_captures
    from millipcd.workflows.real_grid import network_capture

    out.mkdir(parents=True, exist_ok=True)
    capture = capture or import_grid(recording, out, positions)
    depth = depth_cloud(recording)
    lower = split_halves(capture, depth, out)["lower"]
    quarters = {q: network_capture(p, p.parent / f"{q}.rows.capture.h5")[0]
                for q, p in split_halves(lower, depth, out / "quarters").items()}
    state = read_checkpoint(checkpoint)
    n_in, n_out = state["model_config"]["input_points"], (state.get("dataset") or {}).get("output_points") or 4096
    data = out / "data_sweep"
    with Capture(quarters["lower"]) as cap:
        poses = min(patch_poses, cap.num_frames)
    cfg = PatchConfig(poses=poses, stride=max(1, poses // 2), input_points=n_in, output_points=n_out,
                      min_input_points=16, input_max_range=5.0, max_range=5.0)
    if not (data / "dataset.json").is_file():
        dataset_from_captures([quarters["lower"]], data, cfg, split="train", seed=seed, progress=False)
        dataset_from_captures([quarters["upper"]], data, cfg, split="val", seed=seed, progress=False)
    curves = {}
    for lr in lrs:
        run = out / f"sweep_{run_tag(checkpoint, epochs, lr, batch_size, seed, freeze)}"
        if not (run / "last.pt").is_file():
            train(data.resolve(), run, preset="surface", epochs=epochs, batch_size=batch_size, lr=lr, init=checkpoint,
                  freeze=freeze, val_every=1, seed=seed, progress=progress)
        rows = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
        curves[f"{lr:g}"] = [{"epoch": r["epoch"], "val_f": round(r["val_f"], 4),
                              "val_l1_chamfer": round(r["val_l1_chamfer"], 4)} for r in rows if "val_f" in r]
    best = max(((lr, c) for lr, cs in curves.items() for c in cs if c["epoch"] > 0), key=lambda t: t[1]["val_f"])
    manifest = json.loads((data / "dataset.json").read_text())
    return {"checkpoint": str(checkpoint), "capture": str(capture), "counts": manifest["counts"], "curves": curves,
            "best": {"lr": float(best[0]), **best[1]}, "settings": {"epochs": epochs, "patch_poses": patch_poses,
                                                                     "batch_size": batch_size, "seed": seed,
                                                                     "freeze": list(freeze)}}


def sweep_table(result: dict) -> str:
    epochs = [c["epoch"] for c in next(iter(result["curves"].values()))]
    lines = ["| lr | " + " | ".join(f"epoch {e}" for e in epochs) + " |", "|---|" + "---:|" * len(epochs)]
    for lr, cs in result["curves"].items():
        lines.append(f"| {lr} | " + " | ".join(f"{c['val_f']:.3f}" for c in cs) + " |")
    return "\n".join(lines) + "\n(validation F@0.2 m of the lower half's upper-quarter patches)"


def table(result: dict) -> str:
    lines = ["| train half -> scored half | cloud | points | P@0.2 | R@0.2 | F@0.2 | L1-ChD [m] |",
             "|---|---|---:|---:|---:|---:|---:|"]
    for fold in result["folds"]:
        for name, label in (("coarse", "coarse (the network's input)"), ("shipped", "shipped weights"),
                            ("shipped_patches", "shipped, fine-tune's patches"),
                            ("finetuned", "fine-tuned on the other half")):
            s = fold["scores"][name]
            chd = "-" if s["l1_chamfer"] is None else f"{s['l1_chamfer']:.3f}"
            lines.append(f"| {fold['train']} -> {fold['test']} | {label} | {s['points']} | {s['precision']:.2f} | "
                         f"{s['recall']:.2f} | {s['f']:.3f} | {chd} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    from millipcd.weights import default_checkpoint
    from millipcd.workflows.real_grid import default_recording

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, type=Path, help="work folder (steps whose output exists are reused)")
    ap.add_argument("--recording", type=Path, default=default_recording(), help="the grid recording folder")
    ap.add_argument("--capture", type=Path, help="an existing `hw import-grid` capture of it (default: import)")
    ap.add_argument("--positions", help="HxS: import only the centre H stops and S vertical positions")
    ap.add_argument("--checkpoint", type=Path, help="weights to fine-tune and compare (default: the shipped ones)")
    # the defaults are the sweep's pick for weights 0.7.0 on stacked rows (docs/real_grid_scan.md): lr 3e-3,
    # 14 epochs, the score head frozen
    ap.add_argument("--epochs", type=int, default=14)
    ap.add_argument("--lr", type=float, default=3e-3)
    # 16 stacked frames = 32 positions, a third of a half
    ap.add_argument("--patch-poses", type=int, default=16, help="frames of the network's input (a frame is two "
                    "stacked positions) per fine-tuning patch (stride: half)")
    ap.add_argument("--batch-size", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--freeze", default="score", help="comma-separated blocks of the checkpoint kept fixed "
                    "(score, extractor, seed; '' for none; default score)")
    ap.add_argument("--sweep", help="comma-separated learning rates: pick lr and epochs inside the lower half "
                    "(train on its lower quarter, validate on its upper quarter, --epochs at most) instead")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    if not (args.recording / "depth" / "depth000001.mat").is_file():
        ap.error(f"{args.recording}: no depth/depth000001.mat (pass --recording)")
    freeze = tuple(f for f in args.freeze.split(",") if f)
    if args.sweep:
        result = sweep(args.out, args.capture, args.recording, args.checkpoint or default_checkpoint(),
                       args.positions, args.epochs, [float(v) for v in args.sweep.split(",")], args.patch_poses,
                       args.batch_size, args.seed, freeze, not args.quiet)
        print(sweep_table(result))
        print("machine:", json.dumps(machine()))
        print(json.dumps({"benchmark": "finetune_real_grid_sweep", "machine": machine(), **result}))
        return 0
    result = run(args.out, args.capture, args.recording, args.checkpoint or default_checkpoint(), args.positions,
                 args.epochs, args.lr, args.patch_poses, args.batch_size, args.seed, freeze, not args.quiet)
    print(table(result))
    m = machine()
    print("machine:", json.dumps(m))
    print(json.dumps({"benchmark": "finetune_real_grid", "machine": m, **result}))
    return 0


if __name__ == "__main__":
    sys.exit(main())

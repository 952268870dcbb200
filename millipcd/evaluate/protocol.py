"""The evaluation protocol: every patch of a split, each method's cloud scored against the patch's ground
truth by :func:`millipcd.metrics.score_cloud` (the protocol of the scan-level metrics too), the per-patch
rows and their statistics written to ``patches.csv`` and ``results.json``; the report and figures come
from :mod:`millipcd.evaluate.report` and :mod:`millipcd.evaluate.plots`, the methods from
:mod:`millipcd.evaluate.methods`."""

from __future__ import annotations

import csv
import json
import sys
import time
from pathlib import Path

import numpy as np

from millipcd.evaluate.methods import EXTRA_METHODS, LABELS, LEARNED, METHODS, load_models, predict
from millipcd.evaluate.plots import plot_cdf, render_gallery
from millipcd.evaluate.report import METRICS, PRF, median_ratios, report_markdown
from millipcd.metrics import gate_to_range, score_cloud, summarize


def gate_patch_input(path, x: np.ndarray, max_range: float | None) -> tuple[np.ndarray, bool]:
    """The Traditional cloud of a patch and whether it was gated: its distinct input points within
    ``max_range`` [m] of a radar position stored in the patch file (all distinct points, not gated, when
    ``max_range`` is None or the file predates stored positions)."""
    from millipcd.data import read_positions

    x = np.unique(np.asarray(x), axis=0)
    positions = read_positions(path) if max_range is not None else None
    return (x, False) if positions is None else (x[gate_to_range(x, positions, max_range)], True)


def _score_task(task: tuple) -> dict:
    pred, gt, seed, emd_points = task
    return score_cloud(pred, gt, n=emd_points, seed=seed)


def _score_all(tasks: list[tuple], workers: int, progress: bool) -> list[dict]:
    """score_cloud over ``(pred, gt, seed, emd_points)`` tasks, in ``workers`` processes (exact EMD at 2048 points
    takes seconds per pair, so this is where evaluation spends its time)."""
    from tqdm import tqdm

    bar = dict(total=len(tasks), desc="evaluate (exact EMD)", unit="cloud", disable=not progress, file=sys.stderr)
    if workers <= 1:
        return [_score_task(t) for t in tqdm(tasks, **bar)]
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
        return list(tqdm(pool.map(_score_task, tasks), **bar))


def evaluate(data_dir, out_dir, checkpoint=None, deeppoint_checkpoint=None, split: str = "test",
             gallery: int = 4, batch_size: int = 8, seed: int = 0, device: str = "cpu",
             max_patches: int | None = None, workers: int = 1, progress: bool = True,
             checkpoints: dict | None = None, emd_points: int | None = None) -> dict:
    """Evaluate the methods on every patch of ``split`` of ``data_dir``; writes the report files (module
    docstring) into ``out_dir`` and returns the contents of ``results.json``. A method whose checkpoint is
    None is left out (Traditional is always there). ``checkpoints``: {method of the registry
    (:data:`millipcd.evaluate.methods.LEARNED`): checkpoint}, over ``checkpoint`` (MilliPCD) and
    ``deeppoint_checkpoint``. ``workers``: processes for the metrics. ``emd_points``: both clouds of a patch
    resampled to this many points for the exact EMD (default: the ground truth's size; the exact matching
    grows as its cube, about a minute a pair at 4096 points on this project's CPU, 8x less at 2048)."""
    from millipcd.data import PatchDataset, read_manifest

    if emd_points is not None and emd_points < 1:
        raise ValueError(f"evaluate: emd_points must be >= 1, got {emd_points}")
    t0 = time.perf_counter()
    data_dir, out_dir = Path(data_dir), Path(out_dir)
    manifest = read_manifest(data_dir)
    ds = PatchDataset(data_dir, split)
    if len(ds) == 0:
        raise ValueError(f"{data_dir / 'dataset.json'}: no patches in split '{split}'")
    n = len(ds) if max_patches is None else min(len(ds), max_patches)
    checkpoints = {"millipcd": checkpoint, "deeppoint": deeppoint_checkpoint, **(checkpoints or {})}
    unknown = sorted(set(checkpoints) - set(LEARNED))
    if unknown:
        raise ValueError(f"evaluate: no method {unknown[0]!r} (methods: {', '.join(LEARNED)})")
    checkpoint, deeppoint_checkpoint = checkpoints["millipcd"], checkpoints["deeppoint"]
    models = load_models(checkpoints, device)
    methods = [m for m in METHODS if m == "traditional" or m in models]
    entries = [p for p in manifest["patches"] if p["split"] == split][:n]

    inputs, gts = zip(*(ds.load(i) for i in range(n)))
    max_range = manifest.get("build", {}).get("patch", {}).get("max_range")
    gated, was_gated = zip(*(gate_patch_input(ds.files[i], inputs[i], max_range) for i in range(n)))
    gated, positions_known = list(gated), all(was_gated)
    preds = {"traditional": gated, "traditional_ungated": list(inputs)}
    intensities = [ds.load_intensity(i) for i in range(n)]
    for name, model in models.items():
        preds[name] = predict(name, model, list(inputs), batch_size, intensities)
    all_methods = methods + list(EXTRA_METHODS)
    tasks = [(preds[m][i], gts[i].astype(np.float64), seed + i, emd_points) for i in range(n) for m in all_methods]
    scores = iter(_score_all(tasks, workers, progress))
    rows = []
    for i in range(n):
        row = {"index": i, "file": entries[i]["file"], "room": entries[i].get("room", "")}
        for m in all_methods:
            s = next(scores)
            row[f"{m}_l1_chamfer_m"], row[f"{m}_emd_m"] = s["l1_chamfer"], s["emd"]
            row.update({f"{m}_{k}": s[k] for k in PRF})
            row[f"{m}_points"] = s["points"]
        rows.append(row)

    out_dir.mkdir(parents=True, exist_ok=True)
    with (out_dir / "patches.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    stats = {m: {**{k: summarize([r[f"{m}_{k}_m"] for r in rows]) for k in METRICS},
                 **{k: summarize([r[f"{m}_{k}"] for r in rows]) for k in PRF},
                 "points": summarize([r[f"{m}_points"] for r in rows])} for m in all_methods}
    results = {"data_dir": str(data_dir), "split": split, "patches": n,
               "style": manifest.get("build", {}).get("style"),
               "input_points": manifest["input_points"], "output_points": manifest["output_points"],
               "checkpoint": None if checkpoint is None else str(checkpoint),
               "deeppoint_checkpoint": None if deeppoint_checkpoint is None else str(deeppoint_checkpoint),
               "checkpoints": {m: None if c is None else str(c) for m, c in checkpoints.items()},
               "seed": seed, "emd_points": emd_points or manifest["output_points"], "methods": stats, "ratios": median_ratios(stats),
               "traditional_gate_m": max_range if positions_known else None,
               "per_patch": rows}   # the rows of patches.csv
    for key, label in METRICS.items():
        plot_cdf({m: [r[f"{m}_{key}_m"] for r in rows] for m in methods}, f"{label} [m]",
                 out_dir / f"cdf_{key}.png")
    plot_cdf({m: [r[f"{m}_f_0.2"] for r in rows] for m in methods}, "F-score at 0.2 m (higher is better)",
             out_dir / "cdf_f_0.2.png", xlim=(0, 1))
    if gallery > 0:
        pick = np.unique(np.linspace(0, n - 1, min(gallery, n)).round().astype(int))
        render_gallery([{"ground truth": gts[i], **{LABELS[m]: preds[m][i] for m in methods}} for i in pick],
                       [f"{entries[i].get('room', '')} #{i}" for i in pick], out_dir / "gallery.png")
    results["wall_s"] = time.perf_counter() - t0
    (out_dir / "results.json").write_text(json.dumps(results, indent=1))
    (out_dir / "report.md").write_text(report_markdown(results))
    return results



"""Per-patch evaluation of the paper's three methods (Table 6, Fig. 6): Traditional, DeepPoint, MilliPCD.

- Traditional: the patch's coarse ``input`` cloud itself (the imaging code's per-frame clouds merged over
  the patch, the paper's "non-coherent imaging"), gated to the ground truth's range: only the points within
  ``max_range`` (the dataset's ``--gt-max-range``) of a radar position of the patch, as any user would crop
  it. The ungated cloud is the extra row "Traditional (ungated)".
- DeepPoint (:mod:`millipcd.baselines.deeppoint`) and MilliPCD (:mod:`millipcd.model`): their output on
  that input.

Precision, recall and F at 0.1, 0.2 and 0.3 m (:func:`millipcd.metrics.precision_recall_f`) score each
method's cloud as it is. For L1-Chamfer and the exact EMD (metres) it is first brought to the ground
truth's size (2048 points in the paper's datasets) with :func:`millipcd.metrics.resample_to`, seeded by
``seed + patch index``. A method that outputs no point for a patch scores P = R = F = 0 there and no
L1-ChD / EMD (left out of their statistics, counted in ``empty``). ``evaluate`` writes to its output folder:

    patches.csv        one row per patch: file, room, and per method <m>_l1_chamfer_m, <m>_emd_m,
                       <m>_precision_0.2, <m>_recall_0.2, <m>_f_0.2 (and at 0.1, 0.3 m), <m>_points
    results.json       medians / 90th percentiles / means per method and metric, the inputs used, and
                       ``per_patch``: the rows of patches.csv
    report.md          the Table 6 layout (median and 90th percentile of L1-ChD and EMD) and P/R/F
    cdf_l1_chamfer.png, cdf_emd.png, cdf_f_0.2.png   Fig. 6-style CDFs over patches
    gallery.png        a few patches: ground truth, then each method, from one viewpoint per patch
"""

from __future__ import annotations

import csv
import json
import sys
import time
from pathlib import Path

import numpy as np

from millipcd.metrics import THRESHOLDS, emd, empirical_cdf, gate_to_range, l1_chamfer, prf_dict, resample_to, summarize

METHODS = ("traditional", "deeppoint", "millipcd")
EXTRA_METHODS = ("traditional_ungated",)   # rows of the P/R/F table, not of Table 6
LABELS = {"traditional": "Traditional", "deeppoint": "DeepPoint", "millipcd": "MilliPCD",
          "traditional_ungated": "Traditional (ungated)"}
METRICS = {"l1_chamfer": "L1-ChD", "emd": "EMD"}
PRF = [f"{k}_{t:g}" for t in THRESHOLDS for k in ("precision", "recall", "f")]
# Paper Table 6 (real data, metres): (median, p90) per method and metric.
PAPER = {"traditional": {"l1_chamfer": (0.460, 0.636), "emd": (0.673, 0.952)},
         "deeppoint": {"l1_chamfer": (0.329, 0.575), "emd": (0.607, 0.904)},
         "millipcd": {"l1_chamfer": (0.256, 0.405), "emd": (0.496, 0.723)}}


def score_patch(pred, gt, seed: int) -> dict:
    """``{"l1_chamfer", "emd"}`` [m] of ``pred float [N, 3]`` against ``gt float [M, 3]`` after resampling
    ``pred`` to M points (seeded; NaN for an empty ``pred``), and ``precision_t``, ``recall_t``, ``f_t`` at
    each of THRESHOLDS [m] of ``pred`` as it is, and ``points``."""
    pred = np.asarray(pred, dtype=np.float64).reshape(-1, 3)
    out = {"l1_chamfer": float("nan"), "emd": float("nan")}
    if len(pred):
        p = resample_to(pred, len(gt), seed)
        out = {"l1_chamfer": l1_chamfer(p, gt), "emd": emd(p, gt)}
    return {**out, **prf_dict(pred, gt), "points": len(pred)}


def gate_patch_input(path, x: np.ndarray, max_range: float | None) -> tuple[np.ndarray, bool]:
    """The Traditional cloud of a patch and whether it was gated: its distinct input points within
    ``max_range`` [m] of a radar position stored in the patch file (all distinct points, not gated, when
    ``max_range`` is None or the file predates stored positions)."""
    from millipcd.data import read_positions

    x = np.unique(np.asarray(x), axis=0)
    positions = read_positions(path) if max_range is not None else None
    return (x, False) if positions is None else (x[gate_to_range(x, positions, max_range)], True)


def _score_task(task: tuple) -> dict:
    pred, gt, seed = task
    return score_patch(pred, gt, seed)


def _score_all(tasks: list[tuple], workers: int, progress: bool) -> list[dict]:
    """score_patch over ``(pred, gt, seed)`` tasks, in ``workers`` processes (exact EMD at 2048 points
    takes seconds per pair, so this is where evaluation spends its time)."""
    from tqdm import tqdm

    bar = dict(total=len(tasks), desc="evaluate (exact EMD)", unit="cloud", disable=not progress, file=sys.stderr)
    if workers <= 1:
        return [_score_task(t) for t in tqdm(tasks, **bar)]
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
        return list(tqdm(pool.map(_score_task, tasks), **bar))


def _predict(model, inputs: list[np.ndarray], batch_size: int, intensities=None) -> list[np.ndarray]:
    """Model outputs (float32 [N_out, 3] each) for coarse clouds of equal size, in batches (with their
    intensities [N] for a model that reads them)."""
    out = []
    for i in range(0, len(inputs), batch_size):
        x = np.stack(inputs[i:i + batch_size])
        out += list(model.reconstruct(x) if intensities is None
                    else model.reconstruct(x, intensity=np.stack(intensities[i:i + batch_size])))
    return out


def _load_models(checkpoint, deeppoint_checkpoint, device) -> dict:
    models = {}
    if deeppoint_checkpoint is not None:
        from millipcd.baselines.deeppoint import load_deeppoint
        models["deeppoint"] = load_deeppoint(deeppoint_checkpoint, device)[0]
    if checkpoint is not None:
        from millipcd.model import load_checkpoint
        models["millipcd"] = load_checkpoint(checkpoint, device)[0]
    return models


def evaluate(data_dir, out_dir, checkpoint=None, deeppoint_checkpoint=None, split: str = "test",
             gallery: int = 4, batch_size: int = 8, seed: int = 0, device: str = "cpu",
             max_patches: int | None = None, workers: int = 1, progress: bool = True) -> dict:
    """Evaluate the methods on every patch of ``split`` of ``data_dir``; writes the report files (module
    docstring) into ``out_dir`` and returns the contents of ``results.json``. A method whose checkpoint is
    None is left out (Traditional is always there). ``workers``: processes for the metrics."""
    from millipcd.data import PatchDataset, read_manifest

    t0 = time.perf_counter()
    data_dir, out_dir = Path(data_dir), Path(out_dir)
    manifest = read_manifest(data_dir)
    ds = PatchDataset(data_dir, split)
    if len(ds) == 0:
        raise ValueError(f"{data_dir / 'dataset.json'}: no patches in split '{split}'")
    n = len(ds) if max_patches is None else min(len(ds), max_patches)
    models = _load_models(checkpoint, deeppoint_checkpoint, device)
    methods = [m for m in METHODS if m == "traditional" or m in models]
    entries = [p for p in manifest["patches"] if p["split"] == split][:n]

    inputs, gts = zip(*(ds.load(i) for i in range(n)))
    max_range = manifest.get("build", {}).get("patch", {}).get("max_range")
    gated, was_gated = zip(*(gate_patch_input(ds.files[i], inputs[i], max_range) for i in range(n)))
    gated, positions_known = list(gated), all(was_gated)
    preds = {"traditional": gated, "traditional_ungated": list(inputs)}
    intensities = [ds.load_intensity(i) for i in range(n)]
    for name, model in models.items():
        preds[name] = (_predict(model, list(inputs), batch_size, intensities) if name == "millipcd"
                       else _predict(model, list(inputs), batch_size))
    all_methods = methods + list(EXTRA_METHODS)
    tasks = [(preds[m][i], gts[i].astype(np.float64), seed + i) for i in range(n) for m in all_methods]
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
               "seed": seed, "methods": stats, "ratios": median_ratios(stats),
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


def median_ratios(stats: dict) -> dict:
    """MilliPCD's median L1-ChD relative to the baselines (the paper's 0.56× and 0.78×), where present."""
    if "millipcd" not in stats:
        return {}
    mine = stats["millipcd"]["l1_chamfer"]["median"]
    return {f"millipcd_over_{m}_median_l1_chamfer": mine / stats[m]["l1_chamfer"]["median"]
            for m in ("traditional", "deeppoint") if m in stats and stats[m]["l1_chamfer"]["median"] > 0} | {
            f"millipcd_over_{m}_median_f_0.2": stats["millipcd"]["f_0.2"]["median"] / stats[m]["f_0.2"]["median"]
            for m in ("traditional", "deeppoint") if m in stats and stats[m]["f_0.2"]["median"] > 0}


def table6(stats: dict) -> str:
    """The Table 6 layout in Markdown: rows median / 90th percentile of L1-ChD and EMD [m], columns
    Traditional, DeepPoint, MilliPCD ("—" for a method not evaluated), values to 3 decimals."""
    lines = ["| Metric [m] | " + " | ".join(LABELS[m] for m in METHODS) + " |",
             "|---|" + "---:|" * len(METHODS)]
    for stat, stat_label in (("median", "Median"), ("p90", "90th percentile")):
        for key, label in METRICS.items():
            cells = [f"{stats[m][key][stat]:.3f}" if m in stats else "—" for m in METHODS]
            lines.append(f"| {stat_label} {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def report_markdown(results: dict) -> str:
    paper = {m: {k: {"median": v[0], "p90": v[1]} for k, v in d.items()} for m, d in PAPER.items()}
    style = f", style {results['style']}" if results.get("style") else ""
    text = [f"# Evaluation: `{results['data_dir']}` ({results['split']} split{style}, {results['patches']} patches)",
            "", f"Every cloud resampled to the ground truth's {results['output_points']} points (seeded); "
            "L1 Chamfer and exact EMD in metres, lower is better.", "", table6(results["methods"]), ""]
    for key, value in results["ratios"].items():
        base = key.split("_over_")[1].split("_median")[0]
        if key.endswith("l1_chamfer"):
            bar = {"traditional": 0.56, "deeppoint": 0.78}[base]
            text.append(f"- MilliPCD / {LABELS[base]} median L1-ChD: {value:.2f} (paper: {bar})")
        else:
            text.append(f"- MilliPCD / {LABELS[base]} median F@0.2 m: {value:.2f} (higher is better)")
    gate = results.get("traditional_gate_m")
    text += ["", "Precision / recall / F: share of a cloud's points within t of the ground truth, share of the "
             "ground truth within t of the cloud, their harmonic mean (higher is better; clouds as they are, "
             "not resampled). " + (f"Traditional is gated to {gate:g} m of the patch's radar positions, the "
                                   "ground truth's range." if gate else
                                   "This dataset's patches hold no radar positions, so Traditional is not "
                                   "range-gated (rebuild with `dataset derive` to gate it)."), "",
             prf_table(results["methods"]), ""]
    text += ["", "Paper, Table 6 (real data):", "", table6(paper), "",
             f"Checkpoints: MilliPCD `{results['checkpoint']}`, DeepPoint `{results['deeppoint_checkpoint']}`.",
             "Files: `patches.csv` (per patch), `cdf_l1_chamfer.png`, `cdf_emd.png`, `gallery.png`, "
             "`results.json`.", ""]
    return "\n".join(text)


def prf_table(stats: dict) -> str:
    """Markdown: one row per method present, the median over patches of precision / recall / F at each
    of THRESHOLDS and of the number of output points."""
    order = [m for m in (*METHODS, *EXTRA_METHODS) if m in stats]
    head = " | ".join(f"{k[0].upper()}@{t:g}" for t in THRESHOLDS for k in ("precision", "recall", "f"))
    lines = [f"| median | {head} | points |", "|---|" + "---:|" * (3 * len(THRESHOLDS) + 1)]
    for m in order:
        cells = [f"{stats[m][k]['median']:.3f}" for k in PRF]
        lines.append(f"| {LABELS[m]} | " + " | ".join(cells) + f" | {stats[m]['points']['median']:.0f} |")
    return "\n".join(lines)


def plot_cdf(values: dict, xlabel: str, path, xlim=None) -> Path:
    """Fig. 6-style CDF: one step curve per method over ``values: method -> per-patch values``."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(4.5, 3.4))
    for m, v in values.items():
        x, F = empirical_cdf(v)
        ax.step(np.concatenate([[0.0], x]), np.concatenate([[0.0], F]), where="post", label=LABELS.get(m, m))
    ax.set_xlabel(xlabel)
    ax.set_ylabel("CDF")
    ax.set_ylim(0, 1.02)
    ax.set_xlim(*(xlim or (0, None)))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def render_gallery(patches: list[dict], titles: list[str], path, max_points: int = 4096,
                   elev: float = 28.0, azim: float = -60.0) -> Path:
    """One row per patch, one column per cloud (``name -> float [N, 3]`` m, patch frame), all clouds of a
    row drawn with the same camera and axis limits (those of the row's ground truth)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols = list(patches[0])
    fig = plt.figure(figsize=(3.2 * len(cols), 3.0 * len(patches)))
    for r, clouds in enumerate(patches):
        ref = np.asarray(clouds[cols[0]])
        lo, hi = np.percentile(ref, 1, axis=0), np.percentile(ref, 99, axis=0)
        pad = 0.1 * (hi - lo).max() + 1e-3
        lo, hi = lo - pad, hi + pad
        for c, name in enumerate(cols):
            xyz = np.asarray(clouds[name]).reshape(-1, 3)
            n_total = len(xyz)
            outside = int((~np.all((xyz >= lo) & (xyz <= hi), axis=1)).sum())   # cropped by the shared limits
            if len(xyz) > max_points:
                xyz = xyz[np.random.default_rng(c).choice(len(xyz), max_points, replace=False)]
            ax = fig.add_subplot(len(patches), len(cols), r * len(cols) + c + 1, projection="3d")
            ax.scatter(xyz[:, 0], xyz[:, 1], xyz[:, 2], c=xyz[:, 2], cmap="viridis", vmin=lo[2], vmax=hi[2],
                       s=2.5, linewidths=0)
            ax.set_xlim(lo[0], hi[0]); ax.set_ylim(lo[1], hi[1]); ax.set_zlim(lo[2], hi[2])
            ax.set_box_aspect(hi - lo)
            ax.view_init(elev=elev, azim=azim)
            ax.tick_params(labelsize=5)
            ax.set_title(f"{name}\n{n_total:,} points" + (f" ({outside:,} outside view)" if outside else ""),
                         fontsize=8)
            if c == 0:
                ax.text2D(-0.05, 0.5, titles[r], transform=ax.transAxes, rotation=90, va="center", fontsize=8)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path

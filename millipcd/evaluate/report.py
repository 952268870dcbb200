"""The evaluation's report: the paper's Table 6 layout, the P/R/F table, the ratios to the baselines and
``report.md`` (from the contents of ``results.json``; nothing is computed from clouds here)."""

from __future__ import annotations

from millipcd.evaluate.methods import EXTRA_METHODS, LABELS, METHODS
from millipcd.metrics import THRESHOLDS

METRICS = {"l1_chamfer": "L1-ChD", "emd": "EMD"}
PRF = [f"{k}_{t:g}" for t in THRESHOLDS for k in ("precision", "recall", "f")]
# Paper Table 6 (real data, metres): (median, p90) per method and metric.
PAPER = {"traditional": {"l1_chamfer": (0.460, 0.636), "emd": (0.673, 0.952)},
         "deeppoint": {"l1_chamfer": (0.329, 0.575), "emd": (0.607, 0.904)},
         "millipcd": {"l1_chamfer": (0.256, 0.405), "emd": (0.496, 0.723)}}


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
            "", "L1 Chamfer of the clouds as they are, exact EMD of both resampled to "
            f"{results.get('emd_points', results['output_points'])} points (seeded; millipcd.metrics.score_cloud); metres, lower is better.", "", table6(results["methods"]), ""]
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
             "Checkpoints: " + ", ".join(f"{LABELS[m]} `{c}`" for m, c in _checkpoints(results).items()) + ".",
             "Files: `patches.csv` (per patch), `cdf_l1_chamfer.png`, `cdf_emd.png`, `cdf_f_0.2.png`, `gallery.png`, "
             "`results.json`.", ""]
    return "\n".join(text)


def _checkpoints(results: dict) -> dict:
    """{method: checkpoint} of a results dict (results of before ``checkpoints``: the two named keys)."""
    return results.get("checkpoints") or {"millipcd": results.get("checkpoint"),
                                          "deeppoint": results.get("deeppoint_checkpoint")}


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

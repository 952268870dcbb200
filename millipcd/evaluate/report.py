"""The evaluation's report: the paper's Table 6 layout, the P/R/F table, the ratios to the baselines and
``report.md`` (from the contents of ``results.json``; nothing is computed from clouds here)."""

from __future__ import annotations

from millipcd.evaluate.methods import EXTRA_METHODS, LABELS, METHODS, TABLE6
from millipcd.metrics import THRESHOLDS

METRICS = {"l1_chamfer": "L1-ChD", "emd": "EMD"}
PRF = [f"{k}_{t:g}" for t in THRESHOLDS for k in ("precision", "recall", "f")]
# Paper Table 6 (real data, metres): (median, p90) per method and metric.
PAPER = {"traditional": {"l1_chamfer": (0.460, 0.636), "emd": (0.673, 0.952)},
         "deeppoint": {"l1_chamfer": (0.329, 0.575), "emd": (0.607, 0.904)},
         "millipcd": {"l1_chamfer": (0.256, 0.405), "emd": (0.496, 0.723)}}


MILLIPCD = ("millipcd", "millipcd_local")   # the methods whose ratios to the baselines are reported


def median_ratios(stats: dict) -> dict:
    """Each MilliPCD method's median L1-ChD relative to the baselines (the paper's 0.56× and 0.78×) and its
    median F@0.2 m relative to theirs, where present: keys ``<method>_over_<baseline>_median_<metric>``."""
    out = {}
    for mine in (m for m in MILLIPCD if m in stats):
        for metric in ("l1_chamfer", "f_0.2"):
            value = stats[mine][metric]["median"]
            out |= {f"{mine}_over_{b}_median_{metric}": value / stats[b][metric]["median"]
                    for b in ("traditional", "deeppoint") if b in stats and stats[b][metric]["median"] > 0}
    return out


def paired_difference(a: dict, b: dict) -> dict:
    """``a`` against ``b``, each {patch file: value}, on the patches both scored: the mean of the per-patch
    differences a - b, on how many patches a is higher (a tie is not), and how many patches were compared.
    A median over a few dozen patches can move while most patches do not; this says which way they moved."""
    keys = sorted(set(a) & set(b))
    d = [a[k] - b[k] for k in keys]
    return {"mean": sum(d) / max(len(d), 1), "higher_on": sum(x > 0 for x in d), "patches": len(d)}


def _ratio_key(key: str) -> tuple[str, str, str]:
    """(method, baseline, metric) of a :func:`median_ratios` key."""
    method, rest = key.split("_over_")
    base, metric = rest.split("_median_")
    return method, base, metric


def table6(stats: dict) -> str:
    """The Table 6 layout in Markdown: rows median / 90th percentile of L1-ChD and EMD [m], columns
    Traditional, DeepPoint, MilliPCD ("—" for a method not evaluated), then any other learned method
    evaluated (MilliPCD local), values to 3 decimals."""
    cols = [m for m in METHODS if m in TABLE6 or m in stats]
    lines = ["| Metric [m] | " + " | ".join(LABELS[m] for m in cols) + " |",
             "|---|" + "---:|" * len(cols)]
    for stat, stat_label in (("median", "Median"), ("p90", "90th percentile")):
        for key, label in METRICS.items():
            cells = [f"{stats[m][key][stat]:.3f}" if m in stats else "—" for m in cols]
            lines.append(f"| {stat_label} {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def report_markdown(results: dict) -> str:
    paper = {m: {k: {"median": v[0], "p90": v[1]} for k, v in d.items()} for m, d in PAPER.items()}
    style = f", style {results['style']}" if results.get("style") else ""
    text = [f"# Evaluation: `{results['data_dir']}` ({results['split']} split{style}, {results['patches']} patches)",
            "", "L1 Chamfer of the clouds as they are, exact EMD of both resampled to "
            f"{results.get('emd_points', results['output_points'])} points (seeded; millipcd.metrics.score_cloud); metres, lower is better.", "", table6(results["methods"]), ""]
    text += ratio_lines(results["ratios"])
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


def ratio_lines(ratios: dict) -> list[str]:
    """Markdown bullets of :func:`median_ratios`, the paper's bar beside each L1-ChD ratio."""
    text = []
    for key, value in ratios.items():
        method, base, metric = _ratio_key(key)
        if metric == "l1_chamfer":
            bar = {"traditional": 0.56, "deeppoint": 0.78}[base]
            text.append(f"- {LABELS[method]} / {LABELS[base]} median L1-ChD: {value:.2f} (paper: {bar})")
        else:
            text.append(f"- {LABELS[method]} / {LABELS[base]} median F@0.2 m: {value:.2f} (higher is better)")
    return text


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

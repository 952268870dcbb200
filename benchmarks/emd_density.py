"""Is a patch's EMD about where the network draws or about how its points pile up?

The patch EMD (:func:`millipcd.metrics.score_cloud`) brings both clouds to ``--emd-points`` by a uniform random
resample. The ground truth is sampled evenly over the visible surfaces; the network's points follow the
coarse cloud's density, dense where the radar passed close. This scores, per test patch of a dataset, with the
shipped weights (or ``--checkpoint``):

- ``net``: the network's cloud as :mod:`millipcd.evaluate` scores it, and ``coarse`` beside it;
- ``thin_<v>``: the same cloud thinned to one point per ``v`` m voxel before the resample (EMD and F@0.2);
- ``covered``: the ground truth points within 0.2 m of the network's cloud, resampled: the EMD a cloud with
  the network's coverage and the ground truth's even density would reach (coverage alone);
- ``truth_self``: two resamples of the ground truth (the resampling noise floor);
- ``even_<c>``: ``reconstruct --even c`` on the patch (``millipcd.reconstruct.reconstruct_even``: the input
  thinned to one point per 2c m cube, the output to one per c m cube), EMD and F@0.2.

    .venv/bin/python benchmarks/emd_density.py --data runs/a7 [--split test] [--emd-points 2048] [--even 0.15]

Prints one row per patch and the medians, and ends with one JSON line.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import machine  # noqa: E402


def thin(xyz: np.ndarray, voxel: float) -> np.ndarray:
    """One point (the first) per ``voxel`` [m] cell of ``xyz`` float [N, 3]."""
    from millipcd.pointcloud import voxel_first

    return xyz[voxel_first(xyz, voxel)]


def patch_row(x, inten, gt, model, n: int, voxels, evens=()) -> dict:
    from millipcd.metrics import emd, precision_recall_f, resample_to
    from millipcd.reconstruct import reconstruct_even

    pred = model.reconstruct(x[None], intensity=inten[None])[0]
    g = resample_to(gt, n, 0)
    row = {"points": len(pred), "coarse": emd(g, resample_to(x, n, 1)), "net": emd(g, resample_to(pred, n, 1)),
           "net_f": precision_recall_f(pred, gt, 0.2)[2], "truth_self": emd(g, resample_to(gt, n, 7))}
    for v in voxels:
        t = thin(pred, v)
        row[f"thin_{v}"], row[f"thin_{v}_f"] = emd(g, resample_to(t, n, 1)), precision_recall_f(t, gt, 0.2)[2]
    for c in evens:
        e = reconstruct_even(model, x, inten, c)
        row[f"even_{c}"], row[f"even_{c}_f"] = emd(g, resample_to(e, n, 1)), precision_recall_f(e, gt, 0.2)[2]
    covered = gt[cKDTree(pred).query(gt)[0] < 0.2] if len(pred) else gt[:0]
    row["covered"] = emd(g, resample_to(covered, n, 1)) if len(covered) else float("nan")
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", required=True, help="a patch dataset (dataset build)")
    ap.add_argument("--split", default="test")
    ap.add_argument("--checkpoint", default=None, help="default: the shipped weights")
    ap.add_argument("--emd-points", type=int, default=2048)
    ap.add_argument("--voxels", type=float, nargs="+", default=[0.05, 0.1], help="thinning voxels [m]")
    ap.add_argument("--even", type=float, nargs="*", default=[], help="reconstruct --even cells [m]")
    a = ap.parse_args()

    import torch

    from millipcd.data import PatchDataset
    from millipcd.model import load_checkpoint
    from millipcd.weights import default_checkpoint

    torch.set_num_threads(1)
    ds = PatchDataset(a.data, a.split)
    if len(ds) == 0:
        sys.exit(f"{Path(a.data) / 'dataset.json'}: no {a.split} patches")
    model, _ = load_checkpoint(a.checkpoint or default_checkpoint())
    rows = []
    for i in range(len(ds)):
        x, gt = ds.load(i)
        rows.append(patch_row(x, ds.load_intensity(i), gt, model, a.emd_points, a.voxels, a.even))
        print(i, " ".join(f"{k} {v:.3f}" if isinstance(v, float) else f"{k} {v}" for k, v in rows[-1].items()),
              flush=True)
    med = {k: round(float(np.nanmedian([r[k] for r in rows])), 3) for k in rows[0]}
    print("median of", len(rows), "patches:", " ".join(f"{k} {v}" for k, v in med.items()))
    print(json.dumps({"benchmark": "emd_density", "data": str(a.data), "split": a.split, "patches": len(rows),
                      "emd_points": a.emd_points, "median": med, "machine": machine()}))


if __name__ == "__main__":
    main()

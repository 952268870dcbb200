"""Point-cloud distances in metres (numpy/scipy): the paper's evaluation metrics.

- ``l1_chamfer(a, b)`` = 1/2 (mean_p min_g |p - g| + mean_g min_p |g - p|), Euclidean (not squared).
- ``emd(a, b)`` = mean |p - g| under the optimal bijection (exact, ``scipy.optimize.linear_sum_assignment``).
  Clouds of different sizes are first brought to the same size by ``resample_to``.
- ``precision_recall_f(pred, gt, t)``: precision = share of predicted points within t of a ground-truth
  point, recall = share of ground-truth points within t of a predicted point, F = their harmonic mean (the
  standard of 3-D reconstruction benchmarks, e.g. Tanks and Temples). Chamfer and EMD reward a cloud
  spread through the volume when the input says little; these tell a drawn wall from a fog around it.
- ``score_cloud(pred, gt)``: the one protocol that scores a (prediction, ground truth) pair with all of
  these (patch evaluation, scan-level ``cloud_metrics`` and the real grid scan alike).
- ``gate_to_range(points, positions, max_range)``: the points within ``max_range`` of any radar position,
  as the ground truth is cropped (how the coarse cloud is scored fairly against it).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.spatial import cKDTree


def _as_cloud(x, name):
    x = np.asarray(x, dtype=np.float64).reshape(-1, 3)
    if len(x) == 0:
        raise ValueError(f"{name} is an empty point cloud")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name} has non-finite points")
    return x


def l1_chamfer(a, b) -> float:
    """L1 Chamfer distance [m] between clouds a [N, 3] and b [M, 3]."""
    a, b = _as_cloud(a, "a"), _as_cloud(b, "b")
    d_ab = cKDTree(b).query(a)[0]
    d_ba = cKDTree(a).query(b)[0]
    return float(0.5 * (d_ab.mean() + d_ba.mean()))


THRESHOLDS = (0.1, 0.2, 0.3)   # [m] at which precision / recall / F are reported


def precision_recall_f(pred, gt, threshold: float) -> tuple[float, float, float]:
    """``(precision, recall, f)`` of ``pred [N, 3]`` against ``gt [M, 3]`` at distance ``threshold`` [m].

    Nearest-neighbour distances from k-d trees, any sizes; a point exactly at the threshold counts. An
    empty ``pred`` or ``gt`` gives zeros (a method that outputs nothing has drawn nothing), not an error.
    """
    if not threshold > 0:
        raise ValueError(f"precision_recall_f: threshold must be > 0 m, got {threshold}")
    p = np.asarray(pred, dtype=np.float64).reshape(-1, 3)
    g = np.asarray(gt, dtype=np.float64).reshape(-1, 3)
    if len(p) == 0 or len(g) == 0:
        return 0.0, 0.0, 0.0
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(g))):
        raise ValueError("precision_recall_f: non-finite points")
    precision = float(np.mean(cKDTree(g).query(p)[0] <= threshold))
    recall = float(np.mean(cKDTree(p).query(g)[0] <= threshold))
    f = 2 * precision * recall / (precision + recall) if precision + recall > 0 else 0.0
    return precision, recall, float(f)


def prf_dict(pred, gt, thresholds=THRESHOLDS) -> dict:
    """``{"precision_0.2": ..., "recall_0.2": ..., "f_0.2": ..., ...}`` at each threshold [m]."""
    out = {}
    for t in thresholds:
        p, r, f = precision_recall_f(pred, gt, t)
        out.update({f"precision_{t:g}": p, f"recall_{t:g}": r, f"f_{t:g}": f})
    return out


def gate_to_range(points, positions, max_range: float) -> np.ndarray:
    """bool [N]: which ``points [N, 3]`` lie within ``max_range`` [m] of at least one of ``positions
    [F, 3]`` (radar positions, same frame) — the crop that made the ground truth."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    pos = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    if len(pts) == 0 or len(pos) == 0:
        return np.zeros(len(pts), bool)
    return cKDTree(pos).query(pts, distance_upper_bound=max_range)[0] <= max_range


def resample_to(x, n: int, seed: int = 0) -> np.ndarray:
    """x [N, 3] -> [n, 3]: a random subset without replacement when N > n; when N < n all N points plus
    n - N drawn again with replacement. Seeded, so metrics are reproducible."""
    x = np.asarray(x)
    rng = np.random.default_rng(seed)
    if len(x) == n:
        return x
    if len(x) > n:
        return x[np.sort(rng.choice(len(x), n, replace=False))]
    return np.concatenate([x, x[rng.choice(len(x), n - len(x), replace=True)]])


def emd(a, b, seed: int = 0) -> float:
    """Earth mover's distance [m]: mean matched distance under the exact optimal bijection.

    If the sizes differ, ``b`` is resampled to the size of ``a`` with ``resample_to`` (seeded).
    """
    a, b = _as_cloud(a, "a"), _as_cloud(b, "b")
    if len(b) != len(a):
        b = resample_to(b, len(a), seed)
    cost = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=-1)
    rows, cols = linear_sum_assignment(cost)
    return float(cost[rows, cols].mean())


def score_cloud(pred, gt, n: int | None = None, seed: int = 0, with_emd: bool = True) -> dict:
    """The one metric protocol of a (prediction ``[N, 3]``, ground truth ``[M, 3]``) pair [m], for patches
    (:mod:`millipcd.evaluate`) and whole scans (:func:`cloud_metrics`: demo, held-out scans, the real grid scan):

    - ``points``: the prediction's size;
    - ``l1_chamfer`` [m]: L1 Chamfer of both clouds as they are (all points);
    - ``emd`` [m] (only ``with_emd``: it is cubic in ``n``): exact EMD of both clouds brought to ``n`` points
      (default: the ground truth's size) by :func:`resample_to`, the ground truth seeded by ``seed``, the
      prediction by ``seed + 1`` (a cloud of ``n`` points is taken as it is);
    - ``precision_t``, ``recall_t``, ``f_t`` at each of THRESHOLDS [m] of both clouds as they are.

    An empty prediction scores NaN distances (undefined; :func:`summarize` leaves them out) and zero P/R/F.
    """
    pred = np.asarray(pred, dtype=np.float64).reshape(-1, 3)
    gt = np.asarray(gt, dtype=np.float64).reshape(-1, 3)
    n = len(gt) if n is None else n
    out = {"points": int(len(pred)), "l1_chamfer": float("nan")} | ({"emd": float("nan")} if with_emd else {})
    if len(pred):
        out["l1_chamfer"] = l1_chamfer(pred, gt)
        if with_emd:
            out["emd"] = emd(resample_to(gt, n, seed), resample_to(pred, n, seed + 1))
    return {**out, **prf_dict(pred, gt)}


def cloud_metrics(xyz, gt, n: int = 2048, seed: int = 0, with_emd: bool = True) -> dict:
    """:func:`score_cloud` of a scan's cloud at ``n`` points for the EMD, as reported (JSON): values
    rounded to 4 decimals, None for the distances of an empty cloud."""
    s = score_cloud(xyz, gt, n, seed, with_emd)
    return {k: v if k == "points" else (None if np.isnan(v) else round(v, 4)) for k, v in s.items()}


def summarize(values) -> dict:
    """Median, 90th percentile and mean of per-patch values, NaN (a metric undefined for that patch, e.g.
    Chamfer of an empty output) left out and counted in ``empty``."""
    v = np.asarray(values, dtype=np.float64)
    ok = v[np.isfinite(v)]
    if len(ok) == 0:
        return {"median": float("nan"), "p90": float("nan"), "mean": float("nan"), "n": 0, "empty": int(len(v))}
    return {"median": float(np.median(ok)), "p90": float(np.percentile(ok, 90)), "mean": float(ok.mean()),
            "n": int(len(ok)), "empty": int(len(v) - len(ok))}


def empirical_cdf(values) -> tuple[np.ndarray, np.ndarray]:
    """Empirical CDF of per-patch values: ``(x float64 [n] sorted, F float64 [n])`` with F = (1..n) / n,
    i.e. F[i] is the fraction of values <= x[i] (the step curve of the paper's Fig. 6)."""
    x = np.sort(np.asarray(values, dtype=np.float64).ravel())
    return x, np.arange(1, len(x) + 1) / max(len(x), 1)

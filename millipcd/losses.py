"""Training losses of the paper (Eq. 1-3): Chamfer, an approximate EMD, the score loss, and their sum.

All clouds are batched ``[B, N, 3]`` in metres; each loss returns a per-sample ``[B]`` tensor (the
training objective takes the batch mean). ``l1_chamfer`` is the evaluation metric of millipcd.metrics in torch.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
import torch
from scipy.optimize import linear_sum_assignment

from millipcd.model.ops import index_points, nearest_index


def nearest_sq_dist(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Squared distance ``[B, N]`` from each point of ``a [B, N, 3]`` to its nearest point in ``b [B, M, 3]``.

    The neighbour is found by :func:`~millipcd.model.ops.nearest_index` (no gradient); the distance of the
    chosen pair is then recomputed exactly, so identical clouds give exactly 0 and gradients are clean.
    """
    idx = nearest_index(a, b)
    return ((a - index_points(b, idx)) ** 2).sum(-1)


def nearest_sq_dist_both(a: torch.Tensor, b: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Both directions of :func:`nearest_sq_dist`: ``([B, N], [B, M])``."""
    # Two row-wise searches, not one matrix reduced along both dims: argmin over dim -2 of a
    # [B, 2048, 2048] matrix is ~9x slower than over dim -1.
    ia, ib = nearest_index(a, b), nearest_index(b, a)
    return ((a - index_points(b, ia)) ** 2).sum(-1), ((b - index_points(a, ib)) ** 2).sum(-1)


def chamfer(pred: torch.Tensor, gt: torch.Tensor) -> torch.Tensor:
    """Squared-L2 Chamfer distance (Eq. 1) ``[B]`` [m²]: mean_p min_g |p−g|² + mean_g min_p |g−p|²."""
    d_pg, d_gp = nearest_sq_dist_both(pred, gt)
    return d_pg.mean(1) + d_gp.mean(1)


def l1_chamfer(pred: torch.Tensor, gt: torch.Tensor) -> torch.Tensor:
    """L1 Chamfer ``[B]`` [m] = ½(mean_p min_g |p−g| + mean_g min_p |g−p|) (the evaluation metric)."""
    d_pg, d_gp = nearest_sq_dist_both(pred, gt)
    return 0.5 * (d_pg.sqrt().mean(1) + d_gp.sqrt().mean(1))


def _safe_norm(v: torch.Tensor, eps: float = 1e-12) -> torch.Tensor:
    """|v| over the last axis with a finite gradient at 0 (sqrt(|v|² + eps))."""
    return ((v * v).sum(-1) + eps).sqrt()


def emd_approx(pred: torch.Tensor, gt: torch.Tensor, num_points: int = 512,
               generator: torch.Generator | None = None) -> torch.Tensor:
    """Approximate EMD (Eq. 2) ``[B]`` [m]: mean matched distance under the exact optimal bijection
    (``scipy.optimize.linear_sum_assignment``) between random subsamples of ``num_points`` of each cloud.

    ``pred [B, N, 3]``, ``gt [B, M, 3]``. When N == M the same random index set is taken from both (the
    point order of a cloud carries no meaning, so this is still a uniform subsample of each, and identical
    clouds give 0). The matching runs on the CPU without gradient; the gradient flows through the matched
    pairs. A subsample's optimal matching overestimates the full EMD by roughly the subsample's spacing
    (the price of exact matching at CPU speed); ``num_points >= N`` matches the whole clouds.
    """
    B, N, _ = pred.shape
    M = gt.shape[1]
    m = min(num_points, N, M)
    g = generator if generator is not None else torch.Generator().manual_seed(0)
    ip, ig = [], []
    for _ in range(B):  # the same random draws in the same order as one sample at a time
        ip.append(torch.randperm(N, generator=g)[:m])
        ig.append(ip[-1] if N == M else torch.randperm(M, generator=g)[:m])
    p = index_points(pred, torch.stack(ip).to(pred.device))                # [B, m, 3]
    q = index_points(gt, torch.stack(ig).to(gt.device))
    with torch.no_grad():
        cost = torch.cdist(p.double(), q.double()).cpu().numpy()
    workers = min(B, max(1, torch.get_num_threads()))
    if workers > 1:  # scipy's solver releases the GIL: one sample per torch thread
        with ThreadPoolExecutor(workers) as pool:
            cols = list(pool.map(_assignment, cost))
    else:
        cols = [_assignment(c) for c in cost]
    match = torch.as_tensor(np.stack(cols), device=pred.device)
    return _safe_norm(p - index_points(q, match)).mean(1)


def _assignment(cost: np.ndarray) -> np.ndarray:
    """Column matched to each row under the optimal bijection of a square ``cost`` matrix.

    The cost is first reduced (column minima, then row minima subtracted): every bijection's total drops
    by the same constant, so the optimum is the same matching, and scipy's shortest-augmenting-path solver
    needs far fewer steps on it (2.5x on a freshly initialised network's output, which is a tight blob
    far from the ground truth: every row of the raw cost looks alike).
    """
    reduced = cost - cost.min(0, keepdims=True)
    reduced -= reduced.min(1, keepdims=True)
    rows, cols = linear_sum_assignment(reduced)
    return cols[np.argsort(rows)]


def score_target(points: torch.Tensor, gt: torch.Tensor, kind: str = "exp") -> torch.Tensor:
    """Target confidence ``[B, N]`` in [0, 1] of each input point from its distance d [m] to the ground
    truth ``gt [B, M, 3]``.

    ``"exp"``: exp(−d) (the paper's choice). The Table 9 variants, as this code reads them:
    ``"fractional"``: 1 / (1 + d); ``"normalised"``: 1 − d / max(d) per cloud.
    """
    d = nearest_sq_dist(points, gt).sqrt()
    if kind == "exp":
        return torch.exp(-d)
    if kind == "fractional":
        return 1.0 / (1.0 + d)
    if kind == "normalised":
        return 1.0 - d / d.amax(dim=1, keepdim=True).clamp_min(1e-9)
    raise ValueError(f"unknown score target {kind!r} (expected 'exp', 'fractional' or 'normalised')")


def score_loss(score: torch.Tensor, points: torch.Tensor, gt: torch.Tensor, kind: str = "exp") -> torch.Tensor:
    """Score loss (Eq. 3) ``[B]``: MSE between predicted ``score [B, N]`` and :func:`score_target`."""
    return ((score - score_target(points, gt, kind)) ** 2).mean(1)


@dataclass
class LossWeights:
    """L = alpha·L_score + L_EMD + L_ChD + beta·L_seed (paper: alpha = 1, beta = 0.5)."""

    alpha: float = 1.0
    beta: float = 0.5
    emd_points: int = 512
    score_target: str = "exp"


_FAR = 1.0e4   # [m] where masked-out points are parked for nearest-neighbour searches


def _masked(points: torch.Tensor, keep: torch.Tensor) -> torch.Tensor:
    """``points [B, N, 3]`` with the rows where ``keep [B, N]`` is False moved _FAR away (never nearest)."""
    return torch.where(keep[..., None], points, points.new_full((), _FAR))


def local_loss(out: dict, points: torch.Tensor, gt: torch.Tensor, surface_distance: float,
               child_offset: float, child_reach_z: float | None = None) -> dict[str, torch.Tensor]:
    """The local surface decoder's objective (millipcd.model.local) for one batch; scalars, batch means.

    - ``score``: binary cross-entropy of each input point's score against "lies within ``surface_distance``
      of the ground truth" (the score is that probability; inference keeps points above 0.5).
    - ``precision``: mean distance [m] of the children of the points on a surface to the nearest
      ground-truth point (capped at 1 m, so a far ghost's children do not dominate) — pays for points off
      the surface, which Chamfer and EMD trade against coverage.
    - ``coverage``: mean distance [m] of each ground-truth point within reach of a point on a surface
      (``child_offset`` horizontally, ``child_reach_z`` vertically, default the same) to the nearest of
      their children — the recall term, local so that it never asks a child to
      reach a wall that no echo came from (that is what spreads a global decoder's points through the
      volume).
    - ``child_score`` (when the output has ``child_score [B, N, r]``): binary cross-entropy of each child of a
      point on a surface against "lies within ``surface_distance`` of the ground truth".
    ``total`` = score + precision + coverage (+ child_score). (Validation reports the dense output's L1-Chamfer.)
    """
    children = out["children"]                                         # [B, N, r, 3]
    B, N, r, _ = children.shape
    with torch.no_grad():
        on_surface = nearest_sq_dist(points, gt).sqrt() <= surface_distance        # [B, N]
    score = out["score"].clamp(1e-6, 1 - 1e-6)
    parts = {"score": torch.nn.functional.binary_cross_entropy(score, on_surface.to(score.dtype))}
    flat = children.reshape(B, N * r, 3)
    child_on = on_surface[:, :, None].expand(B, N, r).reshape(B, N * r)
    d_child = (nearest_sq_dist(flat, gt) + 1e-12).sqrt().clamp_max(1.0)
    w = child_on.to(flat.dtype)
    parts["precision"] = ((d_child * w).sum(1) / w.sum(1).clamp_min(1.0)).mean()
    with torch.no_grad():   # within reach: a box of child_offset x child_offset x child_reach_z, taken as
        # the ball of radius child_offset in coordinates whose z is shrunk to make the box a cube
        squash = points.new_tensor([1.0, 1.0, child_offset / (child_reach_z or child_offset)])
        near_parent = nearest_sq_dist(gt * squash, _masked(points * squash, on_surface)).sqrt() <= child_offset
    d_gt = (nearest_sq_dist(gt, _masked(flat, child_on)) + 1e-12).sqrt().clamp_max(1.0)
    c = near_parent.to(flat.dtype)
    parts["coverage"] = ((d_gt * c).sum(1) / c.sum(1).clamp_min(1.0)).mean()
    parts["total"] = parts["score"] + parts["precision"] + parts["coverage"]
    if "child_score" in out:
        cs = out["child_score"].reshape(B, N * r).clamp(1e-6, 1 - 1e-6)
        target = (d_child.detach() <= surface_distance).to(cs.dtype)
        bce = torch.nn.functional.binary_cross_entropy(cs, target, reduction="none")
        parts["child_score"] = ((bce * w).sum(1) / w.sum(1).clamp_min(1.0)).mean()
        parts["total"] = parts["total"] + parts["child_score"]
    return parts


def total_loss(out: dict, points: torch.Tensor, gt: torch.Tensor, weights: LossWeights = LossWeights(),
               generator: torch.Generator | None = None, config=None) -> dict[str, torch.Tensor]:
    """The training objective for one batch.

    ``out``: the model's output dict (``dense``, ``seeds``, ``score`` or None); ``points [B, N_in, 3]``
    the network input; ``gt [B, N_out, 3]``. Returns scalars ``total``, ``chamfer``, ``emd``, ``seed``,
    ``score`` (0 without a score predictor), batch means. An output with ``children`` (the local
    decoder, whose ``config`` — a LocalConfig — must then be given) is scored by :func:`local_loss`.
    """
    if "children" in out:
        if config is None:
            raise ValueError("total_loss: the local decoder's loss needs its LocalConfig")
        far = config.far_children > 0
        return local_loss(out, points, gt, config.surface_distance, config.far_offset if far else config.child_offset,
                          config.far_reach_z if far else config.child_reach_z)
    dense = out["dense"]
    parts = {"chamfer": chamfer(dense, gt).mean(),
             "emd": emd_approx(dense, gt, weights.emd_points, generator).mean(),
             "seed": chamfer(out["seeds"], gt).mean()}
    parts["score"] = (score_loss(out["score"], points, gt, weights.score_target).mean()
                      if out.get("score") is not None else dense.new_zeros(()))
    parts["total"] = weights.alpha * parts["score"] + parts["emd"] + parts["chamfer"] + weights.beta * parts["seed"]
    return parts

"""Losses (Eq. 1-3) against analytic values."""

import math

import numpy as np
import pytest
import torch

from millipcd.losses import (LossWeights, chamfer, emd_approx, l1_chamfer, score_loss, score_target,
                             total_loss)


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _grid(n=8, spacing=0.5):
    """A regular n x n x 1 grid [n², 3] with the given spacing [m] (nearest neighbours known exactly)."""
    g = np.stack(np.meshgrid(np.arange(n), np.arange(n), [0.0], indexing="ij"), -1).reshape(-1, 3)
    return torch.tensor(g * spacing, dtype=torch.float32)[None]


def test_chamfer_zero_for_identical_and_permuted_clouds():
    a = torch.randn(2, 300, 3)
    assert torch.equal(chamfer(a, a), torch.zeros(2))
    assert torch.equal(l1_chamfer(a, a[:, torch.randperm(300)]), torch.zeros(2))


def test_chamfer_of_a_small_shift_is_analytic():
    # Shifting a grid of spacing 0.5 by 0.1 keeps each point's nearest neighbour its own copy.
    g = _grid()
    shifted = g + torch.tensor([0.1, 0.0, 0.0])
    assert chamfer(shifted, g).item() == pytest.approx(2 * 0.01, rel=1e-5)
    assert l1_chamfer(shifted, g).item() == pytest.approx(0.1, rel=1e-5)


def test_chamfer_grows_with_displacement():
    g = torch.randn(1, 200, 3)
    values = [chamfer(g + d, g).item() for d in (0.0, 0.05, 0.2, 1.0, 5.0)]
    assert values == sorted(values) and values[0] == 0 and values[-1] > 40


def test_chamfer_unequal_sizes_one_point():
    p, g = torch.zeros(1, 1, 3), torch.tensor([[[3.0, 4.0, 0.0], [0.0, 0.0, 1.0]]])
    # p→g: min = 1; g→p: mean(25, 1) = 13
    assert chamfer(p, g).item() == pytest.approx(14.0)
    assert l1_chamfer(p, g).item() == pytest.approx(0.5 * (1 + 3.0))


def test_emd_of_a_translation_is_its_length():
    # For a pure translation t the identity matching attains the lower bound N|t| of any bijection.
    g = torch.randn(2, 256, 3)
    t = torch.tensor([0.3, -0.4, 0.0])
    got = emd_approx(g + t, g[:, torch.randperm(256)], num_points=256)
    assert torch.allclose(got, torch.full((2,), 0.5), atol=1e-5)


def test_emd_zero_for_identical_clouds_and_grows_with_displacement():
    g = torch.randn(1, 2048, 3)
    assert emd_approx(g, g.clone(), num_points=256).item() < 1e-5
    values = [emd_approx(g + d, g, num_points=256, generator=torch.Generator().manual_seed(1)).item()
              for d in (0.1, 0.5, 2.0)]
    assert values == sorted(values)


def test_emd_penalises_density_where_chamfer_does_not():
    # All of pred on half of gt: Chamfer from pred is 0, but EMD must move half the points.
    g = _grid(16, 0.1)
    half = g[:, g[0, :, 0] < 0.75]
    pred = torch.cat([half, half], dim=1)
    assert l1_chamfer(pred, g).item() < 0.5 * emd_approx(pred, g, num_points=256).item()
    assert emd_approx(pred, g, num_points=256).item() > 0.3


def test_emd_gradient_flows_through_matched_pairs():
    g = torch.zeros(1, 4, 3)
    pred = (g + torch.tensor([1.0, 0.0, 0.0])).requires_grad_()
    emd_approx(pred, g).sum().backward()
    # d/dp mean_i |p_i - q_i| = (p_i - q_i) / |p_i - q_i| / N
    assert torch.allclose(pred.grad, torch.tensor([0.25, 0.0, 0.0]).expand(1, 4, 3), atol=1e-6)


def test_score_targets_at_known_distances():
    gt = torch.zeros(1, 1, 3)
    pts = torch.tensor([[[0.0, 0, 0], [1.0, 0, 0], [0, 2.0, 0]]])
    assert torch.allclose(score_target(pts, gt), torch.tensor([[1.0, math.exp(-1), math.exp(-2)]]))
    assert torch.allclose(score_target(pts, gt, "fractional"), torch.tensor([[1.0, 0.5, 1 / 3]]))
    assert torch.allclose(score_target(pts, gt, "normalised"), torch.tensor([[1.0, 0.5, 0.0]]))
    with pytest.raises(ValueError):
        score_target(pts, gt, "cubic")
    perfect = score_target(pts, gt)
    assert score_loss(perfect, pts, gt).item() == 0
    assert score_loss(torch.zeros_like(perfect), pts, gt).item() == pytest.approx(
        (1 + math.exp(-2) + math.exp(-4)) / 3, rel=1e-6)


def test_total_loss_is_the_weighted_sum():
    torch.manual_seed(0)
    x, gt = torch.randn(2, 32, 3), torch.randn(2, 64, 3)
    out = {"dense": torch.randn(2, 64, 3), "seeds": torch.randn(2, 8, 3), "score": torch.rand(2, 32)}
    w = LossWeights(alpha=2.0, beta=0.25, emd_points=64)
    p = total_loss(out, x, gt, w)
    assert p["total"].item() == pytest.approx(
        2.0 * p["score"].item() + p["emd"].item() + p["chamfer"].item() + 0.25 * p["seed"].item(), rel=1e-6)
    assert p["seed"].item() == pytest.approx(chamfer(out["seeds"], gt).mean().item())
    out["score"] = None
    assert total_loss(out, x, gt, w)["score"].item() == 0


# --- the fast paths against the plain formulations they replace, kept here as the references -----------

def test_nearest_both_ways_equal_brute_force():
    from millipcd.losses import nearest_sq_dist_both
    a, b = torch.randn(2, 70, 3), torch.randn(2, 50, 3)
    d_ab, d_ba = nearest_sq_dist_both(a, b)
    d = ((a[:, :, None] - b[:, None]) ** 2).sum(-1)
    assert torch.allclose(d_ab, d.amin(-1), atol=1e-6) and torch.allclose(d_ba, d.amin(-2), atol=1e-6)


def test_assignment_on_the_reduced_cost_is_the_optimal_matching():
    from scipy.optimize import linear_sum_assignment
    from millipcd.losses import _assignment
    rng = np.random.default_rng(0)
    for spread in (1.0, 0.02):  # a spread cloud, and a tight blob far from the target (hard for the solver)
        p, q = rng.normal(size=(80, 3)) * spread + 3.0, rng.normal(size=(80, 3))
        cost = np.linalg.norm(p[:, None] - q[None], axis=-1)
        rows, cols = linear_sum_assignment(cost)
        assert (_assignment(cost) == cols[np.argsort(rows)]).all()


def test_emd_is_the_same_on_one_and_on_two_threads():
    pred, gt = torch.randn(4, 300, 3), torch.randn(4, 300, 3)
    one = emd_approx(pred, gt, 100, torch.Generator().manual_seed(3))
    n = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        two = emd_approx(pred, gt, 100, torch.Generator().manual_seed(3))
    finally:
        torch.set_num_threads(n)
    assert torch.equal(one, two)


def test_emd_equals_the_per_sample_reference():
    from scipy.optimize import linear_sum_assignment
    for n_gt in (256, 300):  # shared and separate subsample draws
        pred, gt = torch.randn(3, 256, 3, dtype=torch.float64) * 0.1, torch.randn(3, n_gt, 3, dtype=torch.float64)
        g = torch.Generator().manual_seed(5)
        want = []
        for b in range(3):
            ip = torch.randperm(256, generator=g)[:64]
            ig = ip if n_gt == 256 else torch.randperm(n_gt, generator=g)[:64]
            p, q = pred[b, ip], gt[b, ig]
            rows, cols = linear_sum_assignment(torch.cdist(p, q).numpy())
            want.append((p - q[torch.as_tensor(cols[np.argsort(rows)])]).norm(dim=-1).mean())
        got = emd_approx(pred, gt, 64, torch.Generator().manual_seed(5))
        assert torch.allclose(got, torch.stack(want), rtol=1e-9)

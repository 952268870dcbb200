import numpy as np
import pytest

from millipcd.metrics import emd, l1_chamfer, resample_to


def test_identical_clouds_have_zero_distance():
    x = np.random.default_rng(0).random((100, 3))
    assert l1_chamfer(x, x) == 0.0
    assert emd(x, x[::-1]) == pytest.approx(0.0, abs=1e-12)


def test_translation_gives_the_shift():
    x = np.random.default_rng(1).random((64, 3)) * 10   # sparse enough that nearest = own shifted copy
    shift = np.array([0.01, 0.0, 0.0])
    assert l1_chamfer(x, x + shift) == pytest.approx(0.01, rel=1e-6)
    assert emd(x, x + shift) == pytest.approx(0.01, rel=1e-6)


def test_known_small_case():
    a = np.array([[0, 0, 0], [1, 0, 0]], float)
    b = np.array([[0, 0, 0], [0, 0, 0]], float)
    # chamfer: a->b mean(0, 1) = 0.5; b->a mean(0, 0) = 0 -> 0.25
    assert l1_chamfer(a, b) == pytest.approx(0.25)
    # emd: one point must travel 1 m -> mean 0.5; chamfer cannot see that
    assert emd(a, b) == pytest.approx(0.5)


def test_resampling_is_seeded_and_sized():
    x = np.arange(30, dtype=float).reshape(10, 3)
    assert resample_to(x, 4, seed=3).shape == (4, 3)
    np.testing.assert_array_equal(resample_to(x, 25, seed=3), resample_to(x, 25, seed=3))
    assert set(map(tuple, resample_to(x, 25))) == set(map(tuple, x))


def test_empty_cloud_is_an_error():
    with pytest.raises(ValueError, match="empty"):
        l1_chamfer(np.zeros((0, 3)), np.zeros((3, 3)))


def _plane(x0: float, n: int = 41) -> np.ndarray:
    """A 2 m x 2 m plane at x = x0, sampled every 5 cm."""
    u = np.linspace(-1.0, 1.0, n)
    yy, zz = np.meshgrid(u, u)
    return np.stack([np.full(yy.size, x0), yy.ravel(), zz.ravel()], 1)


def test_precision_recall_f_of_two_parallel_planes():
    """Planes 0.15 m apart: every point is 0.15 m from the other plane, so all within 0.2 m, none within 0.1 m."""
    from millipcd.metrics import precision_recall_f

    a, b = _plane(0.0), _plane(0.15)
    assert precision_recall_f(a, b, 0.2) == pytest.approx((1.0, 1.0, 1.0))
    assert precision_recall_f(a, b, 0.1) == (0.0, 0.0, 0.0)


def test_cloud_metrics_of_two_parallel_planes_with_and_without_the_emd():
    """The real grid scan's scores (no EMD) are the protocol's: planes 0.15 m apart, every point 0.15 m from
    the other plane (Chamfer and the matched distance 0.15 m), all within 0.2 m, none within 0.1 m."""
    from millipcd.metrics import cloud_metrics

    a, b = _plane(0.0, 11), _plane(0.15, 11)
    full = cloud_metrics(a, b, n=len(b))            # both at their own size: the matching is a bijection
    assert full["emd"] == pytest.approx(0.15) and full["l1_chamfer"] == pytest.approx(0.15)
    assert (full["f_0.1"], full["f_0.2"], full["precision_0.3"], full["points"]) == (0.0, 1.0, 1.0, 121)
    fast = cloud_metrics(a, b, n=len(b), with_emd=False)
    assert "emd" not in fast and fast == {k: v for k, v in full.items() if k != "emd"}
    assert cloud_metrics(np.zeros((0, 3)), b, with_emd=False)["l1_chamfer"] is None


def test_precision_halves_with_as_many_far_points():
    from millipcd.metrics import precision_recall_f

    gt = _plane(0.0)
    far = gt + np.array([5.0, 0.0, 0.0])
    p, r, f = precision_recall_f(np.concatenate([gt, far]), gt, 0.2)
    assert (p, r) == pytest.approx((0.5, 1.0))
    assert f == pytest.approx(2 * 0.5 / 1.5)


def test_precision_recall_f_of_an_empty_cloud_is_zero():
    from millipcd.metrics import precision_recall_f

    assert precision_recall_f(np.zeros((0, 3)), _plane(0.0), 0.2) == (0.0, 0.0, 0.0)
    assert precision_recall_f(_plane(0.0), np.zeros((0, 3)), 0.2) == (0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="threshold"):
        precision_recall_f(_plane(0.0), _plane(0.0), 0.0)


def test_gate_to_range_keeps_points_near_any_position():
    from millipcd.metrics import gate_to_range

    pts = np.array([[1.0, 0, 0], [4.9, 0, 0], [5.1, 0, 0], [0, 9.0, 0]])
    pos = np.array([[0.0, 0, 0], [0.0, 5.0, 0]])
    assert gate_to_range(pts, pos, 5.0).tolist() == [True, True, False, True]

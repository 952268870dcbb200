"""Point operators (millipcd.model.ops) against brute-force NumPy references."""

import numpy as np
import pytest
import torch

from millipcd.model.ops import (EdgeConv, _fps_torch, ball_query, farthest_point_sample, index_points, knn,
                                square_distance)


@pytest.fixture(autouse=True)
def one_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)  # the 2-core machine is shared; OpenMP spinning on 2 threads is slower
    yield
    torch.set_num_threads(n)


def _cloud(B=2, N=200, C=3, seed=0):
    return np.random.default_rng(seed).normal(size=(B, N, C))


def test_knn_matches_brute_force():
    x = _cloud(C=5)
    idx = knn(torch.from_numpy(x), 7).numpy()
    d = ((x[:, :, None] - x[:, None]) ** 2).sum(-1)
    np.testing.assert_array_equal(idx, np.argsort(d, axis=-1, kind="stable")[..., :7])
    assert (idx[..., 0] == np.arange(200)).all()  # each point is its own nearest neighbour


def test_knn_with_queries_and_k_clamped():
    x, q = _cloud(N=5), _cloud(N=4, seed=1)
    idx = knn(torch.from_numpy(x), 10, torch.from_numpy(q)).numpy()
    assert idx.shape == (2, 4, 5)
    d = ((q[:, :, None] - x[:, None]) ** 2).sum(-1)
    np.testing.assert_array_equal(idx, np.argsort(d, axis=-1)[..., :5])


def _fps_numpy(x, m):
    """Reference FPS: start at the point farthest from the centroid, then farthest from the chosen set."""
    chosen = [int(np.argmax(((x - x.mean(0)) ** 2).sum(-1)))]
    dist = np.full(len(x), np.inf)
    for _ in range(m - 1):
        dist = np.minimum(dist, ((x - x[chosen[-1]]) ** 2).sum(-1))
        chosen.append(int(np.argmax(dist)))
    return chosen


def test_fps_matches_brute_force():
    x = _cloud(N=500)
    idx = farthest_point_sample(torch.from_numpy(x), 32).numpy()
    for b in range(2):
        assert idx[b].tolist() == _fps_numpy(x[b], 32)


def test_fps_spreads_points_over_two_clusters():
    # 2 points must land one in each of two far-apart clusters.
    rng = np.random.default_rng(2)
    x = np.concatenate([rng.normal(0, 0.1, (50, 3)), rng.normal(10, 0.1, (5, 3))])[None]
    idx = farthest_point_sample(torch.from_numpy(x), 2)[0].numpy()
    assert sorted(i >= 50 for i in idx) == [False, True]


def test_ball_query_matches_brute_force():
    x = _cloud(N=300)
    centres = x[:, :20]
    idx = ball_query(torch.from_numpy(x), torch.from_numpy(centres), 0.6, 8).numpy()
    for b in range(2):
        for s in range(20):
            d = ((x[b] - centres[b, s]) ** 2).sum(-1)
            order = np.argsort(d)[:8]
            want = np.where(d[order] <= 0.36, order, order[0])
            assert idx[b, s].tolist() == want.tolist()


def test_ball_query_pads_small_clouds_with_nearest():
    x = torch.tensor([[[0.0, 0, 0], [0.1, 0, 0], [5.0, 0, 0]]])
    idx = ball_query(x, x[:, :1], 1.0, 5)
    assert idx.tolist() == [[[0, 1, 0, 0, 0]]]


def test_index_points_and_square_distance():
    x = torch.from_numpy(_cloud(N=10))
    idx = torch.tensor([[[1, 2], [3, 3]], [[0, 9], [4, 5]]])
    g = index_points(x, idx)
    assert g.shape == (2, 2, 2, 3)
    assert torch.equal(g[1, 0, 1], x[1, 9])
    d = square_distance(x, x)
    assert torch.allclose(d, ((x[:, :, None] - x[:, None]) ** 2).sum(-1), atol=1e-9)


def test_edgeconv_equals_dgcnn_formula():
    # Reference: max over neighbours j of Θ(x_j − x_i) + Φ x_i with Φ = centre + Θ, then the activation.
    torch.manual_seed(0)
    conv = EdgeConv(4, 6, k=5).double()
    x = torch.from_numpy(_cloud(N=30, C=4))
    idx = knn(x, 5)
    theta, phi = conv.neighbour.weight, conv.centre.weight + conv.neighbour.weight
    xj, xi = index_points(x, idx), x[:, :, None, :]
    edge = (xj - xi) @ theta.T + xi @ phi.T + conv.centre.bias
    want = torch.nn.functional.leaky_relu(edge.amax(dim=2), 0.2)
    assert torch.allclose(conv(x), want, atol=1e-12)
    assert torch.allclose(conv(x, idx), want, atol=1e-12)


def test_gather_max_gradient_matches_autograd_of_amax():
    from millipcd.model.ops import gather_max
    a = torch.randn(2, 30, 5, dtype=torch.float64, requires_grad=True)
    idx = knn(torch.randn(2, 30, 3), 4)
    w = torch.randn(2, 30, 5, dtype=torch.float64)
    (gather_max(a, idx) * w).sum().backward()
    g = a.grad.clone()
    a.grad = None
    (index_points(a, idx).amax(dim=2) * w).sum().backward()
    assert torch.allclose(g, a.grad)
    with torch.no_grad():
        assert torch.equal(gather_max(a, idx), index_points(a, idx).amax(dim=2))


# --- the fast paths against the plain formulations they replace, kept here as the references -----------

def _fps_loop_on_xyz(xyz, npoint):
    """The plain formulation: one [B, N, 3] op chain per step."""
    B, N, _ = xyz.shape
    batch = torch.arange(B)
    chosen = torch.empty(B, npoint, dtype=torch.long)
    farthest = ((xyz - xyz.mean(1, keepdim=True)) ** 2).sum(-1).argmax(-1)
    dist = torch.full((B, N), float("inf"), dtype=xyz.dtype)
    for i in range(npoint):
        chosen[:, i] = farthest
        dist = torch.minimum(dist, ((xyz - xyz[batch, farthest][:, None, :]) ** 2).sum(-1))
        farthest = dist.argmax(-1)
    return chosen


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_fps_per_coordinate_loops_equal_the_xyz_loop(dtype):
    x = torch.from_numpy(_cloud(B=3, N=400)).to(dtype) * 0.3
    want = _fps_loop_on_xyz(x, 100)
    assert torch.equal(farthest_point_sample(x, 100), want)                  # CPU: the numpy loop
    assert torch.equal(_fps_torch(x, 100, want[:, 0]), want)                 # other devices: the torch loop
    assert farthest_point_sample(x, 0).shape == (3, 0)
    assert _fps_torch(x, 0, want[:, 0]).shape == (3, 0)


def test_square_distance_equals_the_three_pass_expression():
    a, b = torch.randn(2, 50, 7), torch.randn(2, 60, 7)
    want = ((a * a).sum(-1)[:, :, None] + (b * b).sum(-1)[:, None, :] - 2.0 * a @ b.transpose(1, 2)).clamp_min(0)
    d = square_distance(a, b)
    assert torch.allclose(d, want, rtol=1e-6, atol=1e-5)
    assert torch.equal(d.argmin(-1), want.argmin(-1))


@pytest.mark.parametrize("idx_shape", [(2, 7), (2, 5, 3)])
def test_index_points_equals_advanced_indexing_with_gradient(idx_shape):
    pts = torch.randn(2, 10, 4, dtype=torch.float64, requires_grad=True)
    idx = torch.randint(10, idx_shape)
    batch = torch.arange(2).view(-1, *([1] * (len(idx_shape) - 1)))
    w = torch.randn(*idx_shape, 4, dtype=torch.float64)
    (index_points(pts, idx) * w).sum().backward()
    g = pts.grad.clone()
    pts.grad = None
    (pts[batch, idx] * w).sum().backward()
    assert torch.equal(index_points(pts, idx), pts[batch, idx])
    assert torch.allclose(g, pts.grad, atol=1e-12)
    assert torch.equal(index_points(pts[..., 0], idx), pts[..., 0][batch, idx])  # [B, N] points


def test_first_argmax_is_the_first_maximum_with_ties():
    from millipcd.model.ops import _first_argmax
    for n in (5, 300):  # uint8 ranks, and the max(dim) fallback beyond 255
        x = torch.randint(0, 3, (4, n, 6)).double()  # many ties
        got = _first_argmax(x, x.amax(1), 1)
        want = torch.from_numpy(np.argmax(x.numpy(), axis=1))  # NumPy: first occurrence
        if n <= 255:
            assert torch.equal(got, want)
        assert torch.equal(x.gather(1, got[:, None]).squeeze(1), x.amax(1))


def test_gather_max_in_blocks_equals_gather_then_max(monkeypatch):
    import millipcd.model.ops as ops
    monkeypatch.setattr(ops, "_GATHER_BLOCK_ELEMENTS", 97)  # many uneven blocks
    a = torch.randn(2, 30, 5, dtype=torch.float64, requires_grad=True)
    idx = knn(torch.randn(2, 30, 3), 4)
    w = torch.randn(2, 30, 5, dtype=torch.float64)
    (ops.gather_max(a, idx) * w).sum().backward()
    g = a.grad.clone()
    a.grad = None
    ref = index_points(a, idx).max(dim=2).values
    (ref * w).sum().backward()
    assert torch.equal(ops.gather_max(a, idx), ref)
    assert torch.allclose(g, a.grad, atol=1e-12)
    with torch.no_grad():
        assert torch.equal(ops.gather_max(a, idx), ref)
    torch.set_num_threads(2)  # in one piece (the autouse fixture restores the thread count)
    assert torch.equal(ops.gather_max(a, idx), ref)
    torch.set_num_threads(1)
    # duplicate neighbours (ties): the whole gradient of each output still reaches a once
    idx = torch.zeros(2, 30, 4, dtype=torch.long)
    a.grad = None
    ops.gather_max(a, idx).sum().backward()
    assert torch.equal(a.grad[:, 0], torch.full((2, 5), 30.0, dtype=torch.float64))
    assert (a.grad[:, 1:] == 0).all()


@pytest.mark.parametrize("norm", ["none", "batch"])
def test_shared_mlp_max_over_points_equals_amax_with_gradients(norm):
    from millipcd.model.ops import shared_mlp
    torch.manual_seed(0)
    mlp = shared_mlp([5, 8, 6], norm).double()
    x = torch.randn(3, 40, 5, dtype=torch.float64, requires_grad=True)
    w = torch.randn(3, 6, dtype=torch.float64)
    (mlp.max_over_points(x) * w).sum().backward()
    fast = [x.grad.clone()] + [p.grad.clone() for p in mlp.parameters()]
    x.grad = None
    mlp.zero_grad()
    want = mlp(x).amax(dim=1)
    (want * w).sum().backward()
    assert torch.equal(mlp.max_over_points(x), want)
    for g, p in zip(fast, [x, *mlp.parameters()]):
        assert torch.allclose(g, p.grad, atol=1e-12)
    with torch.no_grad():
        assert torch.equal(mlp.max_over_points(x), want)


def test_shared_mlp_is_a_sequential_without_view_backward_nodes():
    from millipcd.model.ops import shared_mlp
    mlp = shared_mlp([3, 4, 2])
    assert list(mlp.state_dict()) == ["0.weight", "0.bias", "3.weight", "3.bias"]
    y = mlp(torch.randn(2, 5, 6, 3))
    assert y.shape == (2, 5, 6, 2) and "AsStrided" not in type(y.grad_fn).__name__


def test_set_abstraction_skips_padded_slots_with_the_same_values_and_gradients():
    from millipcd.model.extractor import SetAbstraction
    torch.manual_seed(0)
    sa = SetAbstraction(16, 0.5, 8, 2, (8, 12)).double()
    x = torch.randn(2, 60, 3, dtype=torch.float64) * 0.8  # sparse: most groups have padded slots
    f = torch.randn(2, 60, 2, dtype=torch.float64, requires_grad=True)
    idx = ball_query(x, index_points(x, farthest_point_sample(x, 16)), 0.5, 8)
    assert (idx == idx[..., :1]).sum() > 2 * 16 * 3  # the fast path has copies to skip
    w = torch.randn(2, 16, 12, dtype=torch.float64)
    (sa(x, f)[1] * w).sum().backward()
    fast = [f.grad.clone()] + [p.grad.clone() for p in sa.parameters()]
    f.grad = None
    sa.zero_grad()
    sa.rows_independent = False  # the plain path: MLP on every slot, max over the group
    out = sa(x, f)[1]
    (out * w).sum().backward()
    sa.rows_independent = True
    assert torch.allclose(sa(x, f)[1], out, atol=1e-12)
    for g, p in zip(fast, [f, *sa.parameters()]):
        assert torch.allclose(g, p.grad, atol=1e-12)


@pytest.mark.parametrize("C", [3, 4])                           # k-d tree (3-D on CPU), dense ranking
@pytest.mark.parametrize("block", [1, 7 * 2 * 120, 1 << 20])   # one row at a time, 7 rows (ragged end), one piece
def test_nearest_index_and_knn_in_row_blocks_equal_brute_force(monkeypatch, block, C):
    import millipcd.model.ops as ops

    monkeypatch.setattr(ops, "_RANK_BLOCK_ELEMENTS", block)
    monkeypatch.setattr(ops, "_KDTREE_MIN_PAIRS", 1)          # the tree also for these small clouds
    x, q = _cloud(N=120, C=C), _cloud(N=50, C=C, seed=3)
    assert ops._use_kdtree(torch.from_numpy(q), torch.from_numpy(x)) == (C == 3)
    d = ((q[:, :, None] - x[:, None]) ** 2).sum(-1)
    np.testing.assert_array_equal(ops.nearest_index(torch.from_numpy(q), torch.from_numpy(x)).numpy(),
                                  d.argmin(-1))
    np.testing.assert_array_equal(knn(torch.from_numpy(x), 6, torch.from_numpy(q)).numpy(),
                                  np.argsort(d, axis=-1, kind="stable")[..., :6])
    xt = torch.from_numpy(x).requires_grad_()
    assert not ops.nearest_index(xt, xt).requires_grad          # an index search, outside the graph


def test_neighbour_search_of_non_finite_points_does_not_raise(monkeypatch):
    from millipcd.model.ops import nearest_index

    import millipcd.model.ops as ops

    monkeypatch.setattr(ops, "_KDTREE_MIN_PAIRS", 1)
    x = torch.randn(1, 20, 3)
    x[0, 4] = float("nan")
    assert nearest_index(x, torch.randn(1, 30, 3)).shape == (1, 20) and knn(x, 3).shape == (1, 20, 3)

"""Point-cloud operators in plain torch: kNN, farthest point sampling, ball query, EdgeConv.

Batched dense tensors, channels last: points ``[B, N, C]``. They run on CPU and CUDA alike. torch-geometric's
point ops need pyg-lib (not on PyPI), and at these sizes (N <= a few thousand) dense distance matrices are
as fast; only large 3-D neighbour searches on CPU (Chamfer's) go to a k-d tree (scipy). Every sampler here
is permutation invariant up to exact ties, so the networks built on them are too: FPS starts at the point
farthest from the centroid (not at index 0) and ball query keeps the nearest ``nsample`` neighbours inside
the radius (not the first ones in index order).
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn


def square_distance(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Squared Euclidean distances ``[B, N, M]`` between ``a [B, N, C]`` and ``b [B, M, C]``.

    Uses |a|² + |b|² − 2a·b (one matmul); clamped at 0 against rounding. Good for ranking neighbours;
    losses recompute exact distances of the chosen pairs (see :func:`nearest_sq_dist`).
    """
    # One [B, N, M] buffer: |a|² + |b|² written into it, then an in-place GEMM adds −2a·b (the same values
    # as the three-pass expression with its temporaries, bit for bit in the tests; ~2x fewer passes).
    d = torch.add((a * a).sum(-1)[:, :, None], (b * b).sum(-1)[:, None, :])
    return d.baddbmm_(a, b.transpose(1, 2), alpha=-2.0).clamp_min_(0.0)


# Distance-matrix entries per block on CPU (4 MB of float32): a block stays in cache and is reused from the
# heap, which beats both the whole matrix in one piece and 16 MB blocks (figures: benchmarks/bench_model.py).
# 3-D clouds of Chamfer size go to the k-d tree instead; the blocks serve kNN in feature space and small clouds.
_RANK_BLOCK_ELEMENTS = 1 << 20


def neighbour_rank_blocks(q: torch.Tensor, x: torch.Tensor, reduce) -> torch.Tensor:
    """``reduce`` applied to the neighbour affinity of ``x [B, M, C]`` to each row of ``q [B, N, C]``, a
    block of rows at a time; the results ``[B, rows, ...]`` are concatenated along dim 1.

    The affinity of x_j to row i is 2 q_i·x_j − |x_j|² ``[B, rows, M]``, larger for nearer points: minus
    the squared distance plus |q_i|², which orders the neighbours of a row the same way, so a
    nearest-neighbour search needs neither the |q|² pass nor the clamp (and torch's topk of the largest
    is ~10 % cheaper than of the smallest). On CPU the blocks (4 MB) are served from the heap: a fresh
    [16, 2048, 2048] matrix is 268 MB of mmap'ed pages whose first touch cost as much as the matmul.
    """
    B, N = q.shape[:2]
    M = x.shape[1]
    q, x = q.detach(), x.detach()
    # One bmm with the |x_j|² term folded in: [q_i, 1] · [2x_j, −|x_j|²] (a baddbmm's broadcast copy of
    # |x|² into its output cost as much as the matmul).
    q1 = torch.cat([q, q.new_ones(B, N, 1)], dim=-1)
    xt = torch.cat([2.0 * x, -(x * x).sum(-1, keepdim=True)], dim=-1).transpose(1, 2)
    rows = N if q.device.type != "cpu" else max(1, _RANK_BLOCK_ELEMENTS // max(1, B * M))
    out = [reduce(torch.bmm(q1[:, i:i + rows], xt)) for i in range(0, N, rows)]
    return out[0] if len(out) == 1 else torch.cat(out, dim=1)


def _kdtree_knn(q: torch.Tensor, x: torch.Tensor, k: int) -> torch.Tensor:
    """``long [B, N, k]`` nearest first, by a k-d tree per cloud (scipy): for 3-D points on CPU, exact in
    float64 and cheaper than the dense ranking at Chamfer sizes (figures: benchmarks/bench_model.py)."""
    from scipy.spatial import cKDTree

    qn, xn = q.detach().numpy(), x.detach().numpy()   # CPU only (_use_kdtree)
    workers = torch.get_num_threads()
    idx = [cKDTree(xn[b]).query(qn[b], k=[1] if k == 1 else k, workers=workers)[1] for b in range(len(xn))]
    return torch.from_numpy(np.stack(idx).astype(np.int64)).reshape(q.shape[0], q.shape[1], k)


_KDTREE_MIN_PAIRS = 1 << 21   # query x point pairs per cloud from which the k-d tree wins on CPU


def _use_kdtree(q: torch.Tensor, x: torch.Tensor) -> bool:
    # The tree wins from about 1024 x 1024 pairs per cloud; below, building a tree per cloud costs more than
    # the dense ranking (figures: benchmarks/bench_model.py). Not for non-finite points (a diverged
    # network): the tree refuses them, the dense ranking lets the NaN reach the loss, where training sees it.
    return (q.device.type == "cpu" and q.shape[-1] <= 3 and q.shape[1] * x.shape[1] >= _KDTREE_MIN_PAIRS
            and bool(torch.isfinite(q).all()) and bool(torch.isfinite(x).all()))


def nearest_index(q: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    """Index ``long [B, N]`` of the nearest point of ``x [B, M, C]`` to each row of ``q [B, N, C]``."""
    if _use_kdtree(q, x):
        return _kdtree_knn(q, x, 1)[..., 0]
    return neighbour_rank_blocks(q, x, lambda a: a.argmax(-1))


def flat_rows(idx: torch.Tensor, n: int) -> torch.Tensor:
    """``idx long [B, *S]`` (rows of a ``[B, n, ...]`` tensor) → the same rows of its ``[B·n, ...]`` flattening."""
    return idx + (torch.arange(idx.shape[0], device=idx.device) * n).view(-1, *([1] * (idx.dim() - 1)))


def index_points(points: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """Gather rows: ``points [B, N, C]``, ``idx long [B, *S]`` → ``[B, *S, C]``.

    One ``index_select`` of whole rows of the flattened ``[B·N, C]`` points (a row copy per index; ~30%
    faster than advanced indexing ``points[batch, idx]``, and its backward is one ``index_add_``).
    """
    B, N = points.shape[:2]
    rows = points.reshape(B * N, *points.shape[2:]).index_select(0, flat_rows(idx, N).reshape(-1))
    return rows.view(*idx.shape, *points.shape[2:])


def knn(x: torch.Tensor, k: int, query: torch.Tensor | None = None) -> torch.Tensor:
    """Indices ``long [B, Nq, k]`` of the k nearest points of ``x [B, N, C]`` to each query row.

    ``query [B, Nq, C]`` defaults to ``x`` itself (then each point is its own first neighbour). Nearest
    first; k is clamped to N.
    """
    k, q = min(k, x.shape[1]), x if query is None else query
    if _use_kdtree(q, x):
        return _kdtree_knn(q, x, k)
    return neighbour_rank_blocks(q, x, lambda a: a.topk(k, dim=-1, largest=True, sorted=True).indices)


def farthest_point_sample(xyz: torch.Tensor, npoint: int) -> torch.Tensor:
    """Farthest point sampling: indices ``long [B, npoint]`` into ``xyz [B, N, 3]``.

    Starts at the point farthest from the centroid (order independent), then repeatedly takes the point
    farthest from the chosen set. npoint is clamped to N. On CPU the (inherently sequential) loop runs in
    numpy, whose small-array ops cost less than half of torch's dispatch (16 x 1024 -> 512: 29 ms against 70 ms);
    both loops give the same indices, bit for bit.
    """
    xyz = xyz.detach()
    npoint = min(npoint, xyz.shape[1])
    start = ((xyz - xyz.mean(1, keepdim=True)) ** 2).sum(-1).argmax(-1)
    if xyz.device.type == "cpu":
        return torch.from_numpy(_fps_numpy(xyz.numpy(), npoint, start.numpy()))
    return _fps_torch(xyz, npoint, start)


def _fps_numpy(xyz: np.ndarray, npoint: int, farthest: np.ndarray) -> np.ndarray:
    """The FPS loop of :func:`farthest_point_sample` in numpy, from the start indices ``farthest [B]``."""
    B, N, _ = xyz.shape
    # One contiguous [B, N] array per coordinate and preallocated buffers: every op is one small pass.
    # The same squared distances in the same summation order as ((xyz - c) ** 2).sum(-1).
    coords = [np.ascontiguousarray(xyz[..., c]) for c in range(3)]
    dist = np.full((B, N), np.inf, dtype=xyz.dtype)
    d, t = np.empty_like(dist), np.empty_like(dist)
    chosen = np.empty((B, npoint), dtype=np.int64)
    batch = np.arange(B)
    for i in range(npoint):
        chosen[:, i] = farthest
        np.subtract(coords[0], coords[0][batch, farthest][:, None], out=d)
        np.multiply(d, d, out=d)
        for c in coords[1:]:
            np.subtract(c, c[batch, farthest][:, None], out=t)
            np.multiply(t, t, out=t)
            d += t
        np.minimum(dist, d, out=dist)
        farthest = dist.argmax(-1)
    return chosen


def _fps_torch(xyz: torch.Tensor, npoint: int, farthest: torch.Tensor) -> torch.Tensor:
    """The FPS loop of :func:`farthest_point_sample` in torch (any device), from ``farthest long [B]``."""
    B, N, _ = xyz.shape
    # One [B, N] tensor per coordinate: every op in the loop touches B·N elements, below torch's parallel
    # grain at training sizes, so it runs on one thread. On [B, N, 3] each op went parallel, and on a
    # loaded 2-core machine every one of the ~6·npoint OpenMP barriers waits for a descheduled thread
    # (figures: benchmarks/bench_model.py).
    coords = [xyz[..., c].contiguous() for c in range(3)]
    dist = torch.full((B, N), float("inf"), dtype=xyz.dtype, device=xyz.device)
    chosen = []
    for _ in range(npoint):
        chosen.append(farthest)
        f = farthest[:, None]
        d = (coords[0] - coords[0].gather(1, f)) ** 2
        d += (coords[1] - coords[1].gather(1, f)) ** 2
        d += (coords[2] - coords[2].gather(1, f)) ** 2
        torch.minimum(dist, d, out=dist)
        farthest = dist.argmax(-1)
    return torch.stack(chosen, dim=1) if chosen else torch.empty(B, 0, dtype=torch.long, device=xyz.device)


def ball_query(xyz: torch.Tensor, centers: torch.Tensor, radius: float, nsample: int) -> torch.Tensor:
    """Neighbourhoods ``long [B, S, nsample]``: the nearest ``nsample`` points of ``xyz [B, N, 3]`` within
    ``radius`` of each of ``centers [B, S, 3]``; slots with no such point repeat the nearest point.

    Nearest-first (instead of PointNet++'s first-in-index-order) keeps the result order independent.
    """
    d = square_distance(centers.detach(), xyz.detach())
    k = min(nsample, xyz.shape[1])
    dist, idx = d.topk(k, dim=-1, largest=False, sorted=True)
    idx = torch.where(dist <= radius * radius, idx, idx[..., :1])
    if k < nsample:  # fewer points than slots: repeat the nearest
        idx = torch.cat([idx, idx[..., :1].expand(-1, -1, nsample - k)], dim=-1)
    return idx


_GATHER_BLOCK_ELEMENTS = 1 << 19   # gathered neighbour rows per block on CPU (2 MB of float32: cache-sized)


def _first_argmax(x: torch.Tensor, vals: torch.Tensor, dim: int) -> torch.Tensor:
    """Index of the first maximum of ``x`` along ``dim`` given ``vals = x.amax(dim)`` (what ``max(dim)``
    returns, ~2x cheaper on CPU: torch's indexed max over a non-last dim is a scalar loop)."""
    n = x.shape[dim]
    if n > 255:
        return x.max(dim).indices
    shape = [1] * x.dim()
    shape[dim] = n
    rank = torch.arange(n, 0, -1, dtype=torch.uint8, device=x.device).view(shape)   # n .. 1: first wins
    hit = (x == vals.unsqueeze(dim)).view(torch.uint8).mul_(rank)
    # clamp: a NaN row has no hit; max(dim) would point at the NaN, any valid index will do
    return (n - hit.amax(dim).long()).clamp_(max=n - 1)


def _gather_max_blocks(a: torch.Tensor, idx: torch.Tensor, with_src: bool):
    """``(max_j a[b, idx[b, n, j]]  [B, N, C], flat source row b·M + idx of each max  [B, N, C] or None)``.

    On one CPU thread the neighbour rows are gathered ``_GATHER_BLOCK_ELEMENTS`` at a time, so the ``[B, N, k, C]``
    tensor is never materialised (~2x faster than gather-then-max at 16 x 1024 x 16 x 256: no page faults
    on a fresh 268 MB tensor, and the reductions run on cached data).
    """
    B, M, C = a.shape
    N, k = idx.shape[1:]
    flat = flat_rows(idx, M).reshape(B * N, k)
    rows = a.reshape(B * M, C)
    # Blocks only on one CPU thread: with more, each block's ops are OpenMP regions, and on a loaded
    # machine every region waits for a descheduled thread (figures: benchmarks/bench_model.py).
    one_piece = a.device.type != "cpu" or torch.get_num_threads() > 1
    step = B * N if one_piece else max(1, _GATHER_BLOCK_ELEMENTS // (k * C))
    vals = a.new_empty(B * N, C)
    src = idx.new_empty(B * N, C) if with_src else None
    for s in range(0, B * N, step):
        f = flat[s:s + step]
        g = rows.index_select(0, f.reshape(-1)).view(-1, k, C)
        v = g.amax(dim=1)
        vals[s:s + step] = v
        if with_src:
            src[s:s + step] = f.gather(1, _first_argmax(g, v, 1))
    return vals.view(B, N, C), (src.view(B, N, C) if with_src else None)


class _GatherMax(torch.autograd.Function):
    """``out[b, n, c] = max_j a[b, idx[b, n, j], c]`` whose backward scatters into ``a`` directly, so that
    neither pass keeps a ``[B, N, k, C]`` tensor for autograd (amax's backward over it is ~1/3 of a DGCNN
    training step on CPU). The gradient of each output goes to the first neighbour attaining the max."""

    @staticmethod
    def forward(ctx, a, idx):
        vals, src = _gather_max_blocks(a, idx, with_src=True)              # src: rows of a.reshape(B·M, C)
        ctx.save_for_backward(src)
        ctx.rows = a.shape[1]
        return vals

    @staticmethod
    def backward(ctx, grad):
        (src,) = ctx.saved_tensors
        B, N, C = grad.shape
        out = grad.new_zeros(B * ctx.rows, C)
        out.scatter_add_(0, src.reshape(B * N, C), grad.reshape(B * N, C))
        return out.view(B, ctx.rows, C), None


def gather_max(a: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """Max over neighbours: ``a [B, M, C]``, ``idx long [B, N, k]`` (rows of a) → ``[B, N, C]``."""
    if torch.is_grad_enabled() and a.requires_grad:
        return _GatherMax.apply(a, idx)
    return _gather_max_blocks(a, idx, with_src=False)[0]


class ChannelNorm(nn.Module):
    """BatchNorm over the last axis of a ``[..., C]`` tensor (channels-last layout)."""

    def __init__(self, channels: int):
        super().__init__()
        self.bn = nn.BatchNorm1d(channels)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.dim() == 2:  # no reshape: an in-place activation on a view would add a CopySlices node
            return self.bn(x)
        return self.bn(x.reshape(-1, x.shape[-1])).reshape(x.shape)


def make_norm(kind: str, channels: int) -> nn.Module:
    """``"batch"`` → :class:`ChannelNorm`, ``"none"`` → identity."""
    if kind == "batch":
        return ChannelNorm(channels)
    if kind == "none":
        return nn.Identity()
    raise ValueError(f"unknown norm {kind!r} (expected 'batch' or 'none')")


class _LinearLeakyMax(torch.autograd.Function):
    """``out[b, c] = max_n leaky_relu(x[b, n] · W[c] + bias[c])``: ``x [B, N, Cin]`` → ``[B, Cout]``.

    Forward: the same addmm and the same values as the layer followed by ``amax(dim=1)`` (LeakyReLU is
    increasing, so the max of the activations is the activation of the max). Backward: only the row that
    attains each (b, c) max gets a gradient, so dW, dbias and dx are sums over ``B·Cout`` selected rows
    instead of two dense ``[B·N, Cout] x [Cout, Cin]`` products (~0.4 s of a paper-preset step on one core
    for the score predictor's 512 → 512 embedding at N = 1024). Ties go to the first maximal row.
    """

    @staticmethod
    def forward(ctx, x, weight, bias, slope):
        B, N, C_in = x.shape
        z = torch.addmm(bias, x.reshape(B * N, C_in), weight.t()).view(B, N, -1)
        zmax = z.amax(dim=1)
        arg = _first_argmax(z, zmax, 1)                                     # [B, Cout] rows of x
        ctx.save_for_backward(x, weight, zmax, arg)
        ctx.slope = slope
        return torch.nn.functional.leaky_relu(zmax, slope)

    @staticmethod
    def backward(ctx, grad):
        x, weight, zmax, arg = ctx.saved_tensors
        B, N, C_in = x.shape
        gz = torch.where(zmax > 0, grad, grad * ctx.slope)                  # [B, Cout]
        dx = dw = db = None
        if ctx.needs_input_grad[1]:
            dw = torch.einsum("bc,bci->ci", gz, index_points(x, arg))      # x rows [B, Cout, Cin]
        if ctx.needs_input_grad[2]:
            db = gz.sum(0)
        if ctx.needs_input_grad[0]:
            dx = x.new_zeros(B * N, C_in).index_add_(0, flat_rows(arg, N).reshape(-1),
                                                     (gz[:, :, None] * weight).reshape(-1, C_in))
            dx = dx.view(B, N, C_in)
        return dx, dw, db, None


class SharedMLP(nn.Sequential):
    """An ``nn.Sequential`` (same children, same state_dict keys) run on ``[..., C]`` flattened to
    ``[rows, C]`` and reshaped back at the end.

    The same function as applying the layers to the N-D tensor. Linear on an N-D input returns a view of
    its 2-D result, and the in-place LeakyReLU on that view made autograd add CopySlices/AsStrided
    nodes whose backward clones every activation's gradient (~15% of a paper-preset extractor step).
    """

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        lead = x.shape[:-1]
        h = super().forward(x.reshape(-1, x.shape[-1]))
        return h.reshape(*lead, h.shape[-1])

    def max_over_points(self, x: torch.Tensor) -> torch.Tensor:
        """``self(x).amax(dim=1)`` for ``x [B, N, C]`` → ``[B, C_out]``, the same values.

        When the MLP ends in Linear → (no norm) → LeakyReLU and a gradient is needed, the last layer and
        the max run as :class:`_LinearLeakyMax`, whose backward touches only the maximal rows. (A norm
        over the rows, as BatchNorm in training, couples all rows: then the plain path.)
        """
        tail = list(self)[-3:]
        fusable = (len(tail) == 3 and isinstance(tail[0], nn.Linear) and tail[0].bias is not None
                   and isinstance(tail[1], nn.Identity) and isinstance(tail[2], nn.LeakyReLU))
        if not (fusable and torch.is_grad_enabled()):
            return self(x).amax(dim=1)
        B, N = x.shape[:2]
        h = x.reshape(B * N, x.shape[-1])
        for layer in list(self)[:-3]:
            h = layer(h)
        lin, act = tail[0], tail[2]
        return _LinearLeakyMax.apply(h.view(B, N, -1), lin.weight, lin.bias, act.negative_slope)


def shared_mlp(channels: list[int] | tuple[int, ...], norm: str = "none", last_act: bool = True) -> SharedMLP:
    """Per-point MLP on ``[..., C]``: Linear → norm → LeakyReLU(0.2) for each step of ``channels``.

    With ``last_act=False`` the last step is a bare Linear (an output head).
    """
    layers: list[nn.Module] = []
    for i, (c_in, c_out) in enumerate(zip(channels[:-1], channels[1:])):
        layers.append(nn.Linear(c_in, c_out))
        if last_act or i < len(channels) - 2:
            layers += [make_norm(norm, c_out), nn.LeakyReLU(0.2, inplace=True)]
    return SharedMLP(*layers)


class EdgeConv(nn.Module):
    """DGCNN EdgeConv with max aggregation: ``h_i = act(norm(max_j Θ(x_j − x_i) + Φ x_i))`` over the k
    nearest neighbours j of i (in the space of ``x`` unless ``idx`` is given).

    Computed as ``max_j Θ x_j + (Φ − Θ) x_i``: both linear maps run once per point and only the max of
    gathered rows is per edge, k times cheaper than a Linear on ``[B, N, k, 2C]`` edge features
    (``centre`` learns Φ − Θ). Norm and activation come after the max (DGCNN puts them before): the same
    function whenever the norm is increasing (eval-mode BN with positive scale, or none), and it keeps
    norm and activation off the ``[B, N, k, C]`` edge tensor.
    """

    def __init__(self, in_channels: int, out_channels: int, k: int = 16, norm: str = "none"):
        super().__init__()
        self.k = k
        self.neighbour = nn.Linear(in_channels, out_channels, bias=False)
        self.centre = nn.Linear(in_channels, out_channels)
        self.norm = make_norm(norm, out_channels)
        self.act = nn.LeakyReLU(0.2)

    def forward(self, x: torch.Tensor, idx: torch.Tensor | None = None) -> torch.Tensor:
        """``x [B, N, C_in]``, optional ``idx long [B, N, k]`` → ``[B, N, C_out]``."""
        if idx is None:
            idx = knn(x, self.k)
        h = gather_max(self.neighbour(x), idx) + self.centre(x)
        return self.act(self.norm(h))

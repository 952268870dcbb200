"""The local surface decoder (preset "surface"): block shapes and symmetry, the loss's known answers, and a
network that learns to put its output on a surface."""

import numpy as np
import pytest
import torch

from millipcd.losses import local_loss, total_loss
from millipcd.metrics import precision_recall_f
from millipcd.model import MilliPCD, load_checkpoint, preset, save_checkpoint
from millipcd.model.local import ChildOffsets, children_of, select_parents

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _tiny(**kw):
    cfg = dict(input_points=64, output_points=128, children=4, score_edge_channels=(16, 16), score_embed=32,
               score_head=(16,), up_channels=32, k=8, child_offset=0.3, child_reach_z=1.0, use_intensity=False)
    cfg.update(kw)
    return MilliPCD(preset("surface", **cfg))


def test_child_offsets_shape_bound_and_permutation_equivariance():
    torch.manual_seed(0)
    head = ChildOffsets(10, 6, 16, children=5, bound=0.1)
    local, glob = torch.randn(2, 30, 10) * 50, torch.randn(2, 6)
    off, scores = head(local, glob)
    assert off.shape == (2, 30, 5, 3) and off.abs().max() <= 0.1 and scores is None
    perm = torch.randperm(30)
    assert torch.allclose(head(local[:, perm], glob)[0], off[:, perm], atol=1e-6)


def test_parents_are_the_highest_scores_and_their_children_are_gathered():
    score = torch.tensor([[0.1, 0.9, 0.5, 0.7]])
    idx = select_parents(score, 2)
    assert idx.tolist() == [[1, 3]]
    children = torch.arange(4 * 2 * 3, dtype=torch.float32).view(1, 4, 2, 3)
    assert children_of(children, idx).tolist() == [children[0, 1].tolist() + children[0, 3].tolist()]


def test_local_model_shapes_metre_frame_and_equivariance():
    torch.manual_seed(0)
    net = _tiny().eval()
    x = torch.randn(2, 64, 3)
    out = net(x)
    assert out["children"].shape == (2, 64, 4, 3) and out["dense"].shape == (2, 128, 3)
    assert out["score"].shape == (2, 64) and out["seeds"].shape == (2, 32, 3)
    # children within child_offset (0.3 m) of their parent horizontally and child_reach_z (1 m)
    # vertically, in metres
    reach = (out["children"] - x[:, :, None]).abs().amax(dim=(0, 1, 2))
    assert (reach <= torch.tensor([0.3, 0.3, 1.0]) + 1e-6).all()
    perm = torch.randperm(64)
    assert torch.allclose(net(x[:, perm])["children"], out["children"][:, perm], atol=1e-5)


def test_surface_points_keep_the_children_of_confident_distinct_points():
    torch.manual_seed(0)
    net = _tiny().eval()
    x = torch.randn(1, 64, 3)
    x[0, 32:] = x[0, :32]                                   # sampled with replacement: every point twice
    with torch.no_grad():
        out, kept = net(x), net.surface_points(x, threshold=0.0)[0]
        assert kept.shape == (32 * 4, 3)                    # each distinct point once, all kept at 0
        assert net.surface_points(x, threshold=1.0)[0].shape == (0, 3)
        thr = float(out["score"][0, :32].median())
        n_conf = int((out["score"][0, :32] >= thr).sum())
        assert net.surface_points(x, threshold=thr)[0].shape == (n_conf * 4, 3)
    dense = net.reconstruct(x[0].numpy())
    assert isinstance(dense, np.ndarray) and dense.shape[1] == 3


def test_local_loss_known_answers():
    """Children on the ground truth and covering it: precision = coverage = 0; moving every child 0.1 m
    off the plane gives 0.1 m for both (the plane is dense enough that the nearest point is straight below)."""
    u = torch.linspace(-1, 1, 41)
    yy, zz = torch.meshgrid(u, u, indexing="ij")
    gt = torch.stack([torch.zeros_like(yy), yy, zz], -1).reshape(1, -1, 3)[:, :1680]  # 5 cm grid on x = 0
    children = gt.reshape(1, 420, 4, 3)                      # every ground-truth point is a child
    points = children[:, :, 0]                               # of a parent on the plane
    score = torch.full(points.shape[:2], 0.999)
    out = {"children": children, "score": score, "dense": children.reshape(1, -1, 3)}
    parts = local_loss(out, points, gt, surface_distance=0.2, child_offset=0.3)
    assert parts["precision"].item() == pytest.approx(0.0, abs=1e-5)
    assert parts["coverage"].item() == pytest.approx(0.0, abs=1e-5)
    assert parts["score"].item() == pytest.approx(-np.log(0.999), rel=1e-3)    # all on the surface
    shifted = dict(out, children=children + torch.tensor([0.1, 0.0, 0.0]))
    parts = local_loss(shifted, points, gt, surface_distance=0.2, child_offset=0.3)
    assert parts["precision"].item() == pytest.approx(0.1, rel=1e-3)
    assert parts["coverage"].item() == pytest.approx(0.1, rel=1e-3)
    with pytest.raises(ValueError, match="LocalConfig"):
        total_loss(out, points, gt)


def test_intensity_is_an_input_when_the_config_says_so():
    torch.manual_seed(0)
    net = _tiny(use_intensity=True).eval()
    x, inten = torch.randn(1, 64, 3), torch.rand(1, 64) + 0.1
    with pytest.raises(ValueError, match="intensity"):
        net(x)
    with torch.no_grad():
        s = net(x, inten)["score"]
        # only ratios within a cloud count (relative log intensity): a global gain changes nothing
        assert torch.allclose(net(x, 1000 * inten)["score"], s, atol=1e-5)
        contrast = inten.clone()
        contrast[0, :32] *= 100
        assert not torch.allclose(net(x, contrast)["score"], s, atol=1e-4)
    assert net.reconstruct(x[0].numpy(), intensity=inten[0].numpy()).shape[1:] == (3,)


def test_local_checkpoint_round_trip(tmp_path):
    net = _tiny()
    save_checkpoint(tmp_path / "c.pt", net)
    loaded, cfg = load_checkpoint(tmp_path / "c.pt")
    assert cfg.decoder == "local" and cfg.children == 4
    x = torch.randn(1, 64, 3)
    assert torch.equal(loaded(x)["children"], net.eval()(x)["children"])


def _wall_patch(rng, n_in=256):
    """A room corner seen by a radar: ground truth on two walls and the floor (5 cm grid), input = a third
    of the surface points with 8 cm noise plus 25 % ghosts up to 2 m behind the walls."""
    u = np.arange(0.0, 3.0, 0.05)
    a, b = np.meshgrid(u, u)
    a, b = a.ravel(), b.ravel()
    walls = [np.stack([np.full_like(a, 3.0), a - 1.5, b - 1.3], 1), np.stack([a, np.full_like(a, 1.5), b - 1.3], 1),
             np.stack([a, a * 0 + b - 1.5, np.full_like(a, -1.3)], 1)]
    gt = np.concatenate(walls)
    x = gt[rng.choice(len(gt), n_in)] + rng.normal(0, 0.08, (n_in, 3))
    ghosts = rng.random(n_in) < 0.25
    x[ghosts] = rng.uniform([3.3, -1.5, -1.3], [5.0, 1.5, 1.5], (ghosts.sum(), 3))
    return x.astype(np.float32), gt[rng.choice(len(gt), 1024, replace=False)].astype(np.float32)


def _overfit(x, gt, steps: int) -> np.ndarray:
    """A tiny local network trained ``steps`` Adam steps on the one patch ``x`` float32 [N, 3] -> ``gt``; its
    kept children [M, 3]."""
    net = _tiny(input_points=len(x), output_points=512, score_edge_channels=(32, 32), score_embed=64)
    opt = torch.optim.Adam(net.parameters(), lr=3e-3)
    xt, gtt = torch.from_numpy(x)[None], torch.from_numpy(gt)[None]
    for _ in range(steps):
        parts = total_loss(net(xt), xt, gtt, config=net.config)
        opt.zero_grad()
        parts["total"].backward()
        opt.step()
    return net.reconstruct(x)


def test_the_local_network_learns_to_draw_a_surface_it_sees():
    """Overfitting one patch: within a few hundred steps (well under a minute of CPU) the kept children
    lie on the walls (F@0.2 >= 0.9), far above the noisy, ghost-ridden input's F."""
    torch.manual_seed(0)
    x, gt = _wall_patch(np.random.default_rng(0))
    out = _overfit(x, gt, 300)
    f_in, f_out = precision_recall_f(x, gt, 0.2)[2], precision_recall_f(out, gt, 0.2)[2]
    assert f_out >= 0.9 and f_out > f_in + 0.2, (f_in, f_out)


def test_the_local_network_learns_to_draw_the_floor_and_the_ceiling_it_sees():
    """#25's completion test: one patch of a corridor's end (floor 1.3 m below the radar, ceiling 1.5 m above,
    a wall 3 m ahead; 5 cm grid), input 128 points of each surface with 5 cm noise, a quarter of them replaced
    by ghosts behind the wall. Overfit within 400 steps (seconds of CPU), the kept children cover the floor
    and the ceiling each at recall@0.2 >= 0.9 (0.98 and 0.98 measured), where the input covers 0.68 and 0.71."""
    torch.manual_seed(0)
    rng = np.random.default_rng(1)
    u = np.arange(0.0, 3.0, 0.05)
    a, b = (g.ravel() for g in np.meshgrid(u, u))
    floor = np.stack([a, b - 1.5, np.full_like(a, -1.3)], 1)
    ceiling = np.stack([a, b - 1.5, np.full_like(a, 1.5)], 1)
    wall = np.stack([np.full_like(a, 3.0), a - 1.5, b * 2.8 / 3.0 - 1.3], 1)
    n = 384
    x = np.concatenate([s[rng.choice(len(s), n // 3, replace=False)] for s in (floor, ceiling, wall)])
    x += rng.normal(0, 0.05, (n, 3))
    ghosts = rng.random(n) < 0.25
    x[ghosts] = rng.uniform([3.3, -1.5, -1.3], [5.0, 1.5, 1.5], (ghosts.sum(), 3))
    gt = np.concatenate([floor, ceiling, wall])
    x, target = x.astype(np.float32), gt[rng.choice(len(gt), 1024, replace=False)].astype(np.float32)
    out = _overfit(x, target, 400)
    r_out = [precision_recall_f(out, s, 0.2)[1] for s in (floor, ceiling)]
    r_in = [precision_recall_f(x, s, 0.2)[1] for s in (floor, ceiling)]
    assert min(r_out) >= 0.9 and min(np.subtract(r_out, r_in)) > 0.1, (r_out, r_in)


def test_far_children_reach_further_than_the_others():
    torch.manual_seed(0)
    net = _tiny(children=4, far_children=2, far_offset=2.0, far_reach_z=2.5, output_points=128)
    net.offsets.mlp[-1].bias.data.fill_(10.0)                  # saturate tanh: every child at its bound
    x = torch.zeros(1, 64, 3)
    reach = (net(x)["children"] - x[:, :, None]).abs()[0, 0]   # [children, 3] m
    assert torch.allclose(reach[:2], torch.tensor([[0.3, 0.3, 1.0]] * 2), atol=1e-4)
    assert torch.allclose(reach[2:], torch.tensor([[2.0, 2.0, 2.5]] * 2), atol=1e-4)


def test_child_scores_drop_unconfident_children_and_are_trained_on_their_distance():
    torch.manual_seed(0)
    net = _tiny(child_scores=True).eval()
    x = torch.randn(1, 64, 3)
    with torch.no_grad():
        out = net(x)
        assert out["child_score"].shape == (1, 64, 4) and 0 < out["child_score"].min() <= out["child_score"].max() < 1
        # the same children as without child scores, only fewer of them: a threshold of 0 keeps them all
        assert net.surface_points(x, threshold=0.0)[0].shape == (64 * 4, 3)
        thr = float(out["child_score"].median())
        parent_ok = out["score"][0] >= thr
        n_kept = int((out["child_score"][0][parent_ok] >= thr).sum())
        assert net.surface_points(x, threshold=thr)[0].shape == (n_kept, 3)
    # known answer: two children per parent on the plane, two 0.5 m off it; a child score of 0.5 everywhere
    # costs ln 2, and the right scores (on: 0.999, off: 0.001) cost -ln 0.999
    u = torch.linspace(-1, 1, 41)
    yy, zz = torch.meshgrid(u, u, indexing="ij")
    gt = torch.stack([torch.zeros_like(yy), yy, zz], -1).reshape(1, -1, 3)[:, :1680]
    on = gt.reshape(1, 840, 2, 3)
    children = torch.cat([on, on + torch.tensor([0.5, 0.0, 0.0])], 2)             # [1, 840, 4, 3]
    base = {"children": children, "score": torch.full((1, 840), 0.999), "dense": children.reshape(1, -1, 3)}
    half = local_loss(dict(base, child_score=torch.full((1, 840, 4), 0.5)), on[:, :, 0], gt, 0.2, 0.3)
    assert half["child_score"].item() == pytest.approx(np.log(2), rel=1e-4)
    right = torch.tensor([0.999, 0.999, 0.001, 0.001]).expand(1, 840, 4)
    good = local_loss(dict(base, child_score=right), on[:, :, 0], gt, 0.2, 0.3)
    assert good["child_score"].item() == pytest.approx(-np.log(0.999), rel=1e-3)
    assert good["total"].item() == pytest.approx(half["total"].item() - np.log(2) - np.log(0.999), rel=1e-4)


def test_child_keep_threshold_is_its_own_when_set():
    torch.manual_seed(0)
    net = _tiny(child_scores=True, child_keep_threshold=0.999999).eval()
    x = torch.randn(1, 64, 3)
    assert net.surface_points(x, threshold=0.0)[0].shape == (0, 3)      # parents all kept, no child kept
    with pytest.raises(ValueError, match="child_keep_threshold"):
        _tiny(child_scores=True, child_keep_threshold=1.5)


def test_far_children_keep_their_own_threshold():
    """Near children of the points scoring >= keep_threshold, far ones (the last far_children) of those
    scoring >= far_keep_threshold; an explicit threshold applies to both."""
    torch.manual_seed(0)
    x = torch.randn(1, 64, 3)
    net = _tiny(far_children=2).eval()
    with torch.no_grad():
        out = net(x)
    score, kids = out["score"][0], out["children"][0]                                  # [64], [64, 4, 3]
    near, far = float(score.quantile(0.25)), float(score.quantile(0.75))
    for name, v in (("keep_threshold", near), ("far_keep_threshold", far)):
        setattr(net.config, name, v)
    kept = net.surface_points(x)[0]
    expect = torch.cat([kids[score >= near][:, :2].reshape(-1, 3), kids[score >= far][:, 2:].reshape(-1, 3)])
    assert kept.shape == expect.shape and int((score >= near).sum()) > int((score >= far).sum()) > 0
    assert torch.equal(torch.sort(kept.flatten())[0], torch.sort(expect.flatten())[0])
    assert net.surface_points(x, threshold=near)[0].shape == (int((score >= near).sum()) * 4, 3)
    with pytest.raises(ValueError, match="far_keep_threshold"):
        _tiny(far_children=2, far_keep_threshold=1.0)

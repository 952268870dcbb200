"""Network blocks and the full model: shapes, permutation symmetry, presets, checkpoints, reconstruct."""

import numpy as np
import pytest
import torch

from millipcd.losses import chamfer, score_loss
from millipcd.model import MilliPCD, PRESETS, load_checkpoint, preset, save_checkpoint, upsampling_ratios
from millipcd.model.extractor import FeatureExtractor
from millipcd.model.generator import SeedGenerator, UpsamplingBlock
from millipcd.model.score import ScorePredictor
from millipcd.testing.models import tiny_millipcd as _tiny


@pytest.fixture(autouse=True)
def one_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    yield
    torch.set_num_threads(n)


def test_score_predictor_shape_range_and_permutation_equivariance():
    net = ScorePredictor((16, 16, 32), 32, (16,), k=8)
    x = torch.randn(2, 100, 3)
    s = net(x)
    assert s.shape == (2, 100) and ((s > 0) & (s < 1)).all()
    perm = torch.randperm(100)
    assert torch.allclose(net(x[:, perm]), s[:, perm], atol=1e-6)


def test_feature_extractor_shape_and_permutation_invariance():
    net = FeatureExtractor(((32, 0.4, 8, (16, 32)), (8, 0.8, 8, (32, 64))), (64,), code_dim=48, in_channels=1)
    x, score = torch.randn(2, 100, 3), torch.rand(2, 100)
    code = net(x, score)
    assert code.shape == (2, 48)
    perm = torch.randperm(100)
    assert torch.allclose(net(x[:, perm], score[:, perm]), code, atol=1e-5)
    assert not torch.allclose(net(x, 1 - score), code, atol=1e-5)  # the score channel is used


def test_set_abstraction_equals_pointnet2_grouping():
    # Reference: MLP over the grouped rows [(x_j - c) / r, f_j], max over each group.
    from millipcd.model.extractor import SetAbstraction
    from millipcd.model.ops import ball_query, farthest_point_sample, index_points
    sa = SetAbstraction(16, 0.7, 8, 2, (8, 12)).double()
    x, f = torch.randn(2, 60, 3, dtype=torch.float64), torch.randn(2, 60, 2, dtype=torch.float64)
    centres, out = sa(x, f)
    c = index_points(x, farthest_point_sample(x, 16))
    idx = ball_query(x, c, 0.7, 8)
    rows = torch.cat([(index_points(x, idx) - c[:, :, None]) / 0.7, index_points(f, idx)], dim=-1)
    h = torch.nn.functional.leaky_relu(sa.first(rows), 0.2)
    assert torch.equal(centres, c)
    assert torch.allclose(out, sa.mlp(h).amax(dim=2), atol=1e-12)


def test_seed_generator_and_upsampling_shapes():
    seeds, feats = SeedGenerator(code_dim=24, num_seeds=10, channels=8)(torch.randn(3, 24))
    assert seeds.shape == (3, 10, 3) and feats.shape == (3, 10, 8)
    up = UpsamplingBlock(24, channels=8, ratio=4, k=4, prev_channels=8, offset_scale=0.1)
    xyz, h = up(seeds, torch.randn(3, 24), feats)
    assert xyz.shape == (3, 40, 3) and h.shape == (3, 40, 8)
    # children stay within offset_scale of their parent point (bounded tanh offsets)
    parent = seeds.repeat_interleave(4, dim=1)
    assert ((xyz - parent).abs() <= 0.1 + 1e-6).all()


def test_full_model_output_shapes_and_metre_frame():
    net = _tiny(frame="centroid")
    x = torch.randn(2, 64, 3) * 0.5 + torch.tensor([10.0, -3.0, 1.0])
    out = net(x)
    assert out["score"].shape == (2, 64) and out["seeds"].shape == (2, 16, 3)
    assert [s.shape[1] for s in out["stages"]] == [32, 64, 128]
    assert out["dense"].shape == (2, 128, 3)
    # outputs come back in the input's frame (normalisation is internal): in the centroid frame an untrained
    # network's output sits near the input's centre. Tolerance: the input's RMS radius (0.5 * sqrt(3) =
    # 0.87 m; measured 0.27-0.34 m over five seeds); without the centre put back it would be 10.5 m off.
    rms = ((x - x.mean(1, keepdim=True)) ** 2).sum(-1).mean(1).sqrt()
    assert ((out["dense"].mean(1) - x.mean(1)).norm(dim=-1) < rms).all()
    # the centroid frame makes the network exactly equivariant to translation and scaling about the centre;
    # 1e-5 m: float32 rounding at 10 m coordinates (measured 1.9e-6)
    shift, c = torch.tensor([5.0, -2.0, 0.5]), x.mean(1, keepdim=True)
    with torch.no_grad():
        dense = net(x)["dense"]
        torch.testing.assert_close(net(x + shift)["dense"], dense + shift, atol=1e-5, rtol=0)
        torch.testing.assert_close(net(c + 2 * (x - c))["dense"], c + 2 * (dense - c), atol=1e-5, rtol=0)


def test_model_and_losses_run_off_the_cpu(monkeypatch):
    """The branches a CUDA device takes (dense neighbour ranking in one piece, the torch FPS loop, gathers
    in one piece, no k-d tree), on the meta device: tensors without data, so a CPU-only call (``.numpy()``,
    scipy) or a tensor made on the CPU inside the network or the losses fails here as it would on a GPU.
    (No GPU in CI. The EMD's matching runs on the CPU by design and is left out.)"""
    import torch.fx.experimental._config as fx_config

    # the set abstraction's distinct-slot selection is a nonzero(), which meta tensors cannot size
    monkeypatch.setattr(fx_config, "meta_nonzero_assume_all_nonzero", True)
    model = _tiny().to("meta")
    x, gt = torch.randn(2, 64, 3, device="meta"), torch.randn(2, 128, 3, device="meta")
    out = model(x)
    assert out["dense"].device.type == "meta" and out["dense"].shape == (2, 128, 3)
    loss = chamfer(out["dense"], gt).mean() + chamfer(out["seeds"], gt).mean() + score_loss(out["score"], x, gt).mean()
    loss.backward()
    grads = [p.grad for p in model.parameters()]
    assert all(g is not None and g.device.type == "meta" for g in grads)
    with torch.no_grad():
        assert model.eval()(x)["dense"].device.type == "meta"


def test_model_without_score_predictor():
    net = _tiny(use_score=False)
    assert net.score is None
    out = net(torch.randn(1, 64, 3))
    assert out["score"] is None and out["dense"].shape == (1, 128, 3)
    assert sum(p.numel() for p in net.parameters()) < sum(p.numel() for p in _tiny().parameters())


def test_presets_sizes():
    paper = MilliPCD(PRESETS["paper"])
    n = sum(p.numel() for p in paper.parameters())
    assert n == 6_084_813  # this implementation's paper preset, counted (the paper: ~5.7 M)
    assert (PRESETS["paper"].input_points, PRESETS["paper"].output_points) == (1024, 2048)
    small = sum(p.numel() for p in MilliPCD(PRESETS["small"]).parameters())
    assert small * 4 * 3 < 5e6  # weights + two Adam moments under 5 MB
    # the torch-free CLI lists every preset, each with a default length of run
    from millipcd.train_config import DEFAULT_EPOCHS, PRESET_NAMES

    assert set(PRESET_NAMES) == set(PRESETS) == set(DEFAULT_EPOCHS)


@pytest.mark.parametrize("out, ratios", [(1024, (2, 2, 4)), (2048, (2, 4, 4)), (4096, (4, 4, 4))])
def test_upsampling_ratios_of_the_paper(out, ratios):
    assert upsampling_ratios(out, 64) == ratios
    assert preset("paper", output_points=out).ratios == ratios


def test_bad_configs_raise():
    with pytest.raises(ValueError, match="power of two"):
        upsampling_ratios(1000, 64)
    with pytest.raises(ValueError, match="output_points"):
        preset("small", ratios=(2, 2, 2))
    with pytest.raises(ValueError, match="unknown preset"):
        preset("huge")
    with pytest.raises(ValueError, match=r"\[B, N, 3\]"):
        _tiny()(torch.randn(64, 3))


def test_reconstruct_numpy_resampling_and_mode(tmp_path):
    net = _tiny().train()
    pts = np.random.default_rng(0).normal(size=(100, 3)).astype(np.float32)
    dense = net.reconstruct(pts)
    assert isinstance(dense, np.ndarray) and dense.shape == (128, 3) and dense.dtype == np.float32
    assert net.training  # mode restored
    np.testing.assert_array_equal(net.reconstruct(pts), dense)  # seeded resampling
    batch = net.reconstruct(torch.from_numpy(pts[:64])[None].repeat(3, 1, 1))
    assert isinstance(batch, torch.Tensor) and batch.shape == (3, 128, 3)
    with pytest.raises(ValueError):
        net.reconstruct(np.zeros((0, 3)))


def test_checkpoint_round_trip(tmp_path):
    net = _tiny(norm="batch").eval()
    x = torch.randn(2, 64, 3)
    save_checkpoint(tmp_path / "m.pt", net, epoch=3)
    model, cfg = load_checkpoint(tmp_path / "m.pt")
    assert cfg == net.config and not model.training
    assert torch.equal(model(x)["dense"], net(x)["dense"])


def test_load_checkpoint_errors_name_the_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.pt"):
        load_checkpoint(tmp_path / "nope.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="junk.pt"):
        load_checkpoint(tmp_path / "junk.pt")
    torch.save({"a": 1}, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="other.pt: not a MilliPCD checkpoint"):
        load_checkpoint(tmp_path / "other.pt")

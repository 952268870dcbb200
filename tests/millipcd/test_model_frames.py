"""The network's input frame (sensor vs centroid) and seeds taken from the input (``input_seeds``)."""

import pytest
import torch

from millipcd.model import ModelConfig, normalise, preset
from millipcd.model.network import select_input_seeds
from millipcd.testing.models import tiny_millipcd as _tiny


@pytest.fixture(autouse=True)
def _one_thread(one_torch_thread):
    torch.manual_seed(0)


def test_sensor_frame_keeps_origin_and_metric_scale():
    x = torch.randn(2, 50, 3) + torch.tensor([4.0, 0.0, -1.0])
    xn, centre, scale = normalise(x, "sensor", 2.5)
    assert torch.equal(centre, torch.zeros(2, 1, 3)) and torch.equal(scale, torch.full((2, 1, 1), 2.5))
    assert torch.allclose(xn * 2.5, x)
    # the same cloud moved away from the radar looks different to the network (it does in the centroid frame)
    far = normalise(x + 3.0, "sensor", 2.5)[0]
    assert not torch.allclose(far, xn, atol=0.5)
    assert torch.allclose(normalise(x + 3.0, "centroid")[0], normalise(x, "centroid")[0], atol=1e-5)


def test_centroid_frame_is_unit_rms_about_the_mean():
    x = torch.randn(1, 200, 3) * 3.0 + 7.0
    xn, centre, scale = normalise(x, "centroid")
    assert torch.allclose(xn.mean(1), torch.zeros(1, 3), atol=1e-5)
    assert abs(float((xn ** 2).sum(-1).mean()) - 1.0) < 1e-4
    assert torch.allclose(xn * scale + centre, x, atol=1e-5)
    with pytest.raises(ValueError, match="unknown frame"):
        normalise(x, "world")


def test_configs_saved_before_the_frame_field_load_as_centroid():
    d = preset("small").to_dict()
    assert d["frame"] == "sensor"
    del d["frame"]
    assert ModelConfig.from_dict(d).frame == "centroid"
    with pytest.raises(ValueError, match="frame"):
        preset("small", frame="world")
    with pytest.raises(ValueError, match="frame_scale"):
        preset("small", frame_scale=0.0)


def test_select_input_seeds_takes_spread_confident_points():
    # 20 confident points on a line (x = 0..19), 44 unconfident ones elsewhere
    good = torch.stack([torch.arange(20.0), torch.zeros(20), torch.zeros(20)], -1)
    bad = torch.randn(44, 3) + torch.tensor([0.0, 50.0, 0.0])
    x = torch.cat([bad[:22], good, bad[22:]])[None]
    score = torch.cat([torch.full((22,), 0.1), torch.full((20,), 0.9), torch.full((22,), 0.1)])[None]
    seeds = select_input_seeds(x, score, 5)
    assert seeds.shape == (1, 5, 3)
    assert torch.all(seeds[0, :, 1] == 0)                      # only confident points (2n = 10 candidates)
    # FPS spreads them: the two ends of the confident top-10 candidates are both chosen
    top = x[0, score[0].topk(10).indices, 0]
    assert {float(top.min()), float(top.max())} <= set(seeds[0, :, 0].tolist())
    assert select_input_seeds(x, None, 5).shape == (1, 5, 3)   # no score predictor: FPS over all points


def test_input_seeds_are_input_points_and_shapes_hold():
    net = _tiny(input_seeds=6)
    x = torch.randn(2, 64, 3)
    out = net(x)
    assert out["seeds"].shape == (2, 16, 3) and out["dense"].shape == (2, 128, 3)
    picked = out["seeds"][:, 10:]                               # the last 6 seeds come from the input
    d = torch.cdist(picked, x).amin(-1)
    assert torch.all(d < 2e-3)                                 # (cdist rounding)
    assert not torch.all(torch.cdist(out["seeds"][:, :10], x).amin(-1) < 2e-3)
    # permutation of the input permutes nothing in the output set (FPS starts from the farthest point)
    perm = torch.randperm(64)
    net.eval()
    with torch.no_grad():
        a, b = net(x)["dense"], net(x[:, perm])["dense"]
    assert torch.allclose(a.sort(1).values, b.sort(1).values, atol=1e-4)
    with pytest.raises(ValueError, match="input_seeds"):
        _tiny(input_seeds=16)


def test_input_seeds_without_score_predictor():
    out = _tiny(input_seeds=4, use_score=False)(torch.randn(1, 64, 3))
    assert out["dense"].shape == (1, 128, 3)

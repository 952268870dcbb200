"""One config class and one network class per decoder: presets map to their class, a field of the other decoder
is an error, and checkpoints of every stored config version load into the right class."""

import dataclasses

import pytest
import torch

from millipcd.model import (PRESETS, GlobalConfig, GlobalMilliPCD, LocalConfig, LocalMilliPCD, MilliPCD, ModelConfig,
                            load_checkpoint, preset, save_checkpoint)
from millipcd.testing.models import TINY_MILLIPCD

pytestmark = pytest.mark.usefixtures("one_torch_thread")

# model_config of a small-preset run as `millipcd train` stored it while one class held both decoders: every
# field of both, and `decoder`
OLD_GLOBAL = {
    "input_points": 64, "output_points": 128, "use_score": True, "k": 16, "norm": "none",
    "score_edge_channels": (32, 32, 64), "score_embed": 128, "score_head": (64,),
    "sa": ((32, 0.5, 8, (16, 16)), (8, 1.0, 8, (32,))), "sa_global": (128,), "code_dim": 128, "num_seeds": 16,
    "input_seeds": 8, "seed_channels": 32, "ratios": (2, 2, 2), "up_channels": 48, "offset_scale": 0.5,
    "frame": "sensor", "frame_scale": 3.0, "decoder": "global", "children": 8, "child_offset": 0.3,
    "child_reach_z": 0.3, "far_children": 0, "far_offset": 2.0, "far_reach_z": 2.5, "far_keep_threshold": None,
    "surface_distance": 0.2, "child_scores": False, "child_keep_threshold": None, "keep_threshold": 0.5,
    "dynamic_graph": True, "use_intensity": False}
# the same run's local twin (weights 0.3.0-era: no far_keep_threshold yet), as JSON gives it back (lists)
OLD_LOCAL = {**{k: v for k, v in OLD_GLOBAL.items() if k != "far_keep_threshold"}, "decoder": "local",
             "children": 4, "score_edge_channels": [16, 16], "score_embed": 32, "score_head": [16], "up_channels": 32,
             "k": 8, "child_reach_z": 1.0, "sa": [[32, 0.5, 8, [16, 16]], [8, 1.0, 8, [32]]]}
# the first stored version: no frame (the centroid frame then), no decoder (the paper's was the only one)
FIRST = {k: OLD_GLOBAL[k] for k in ("input_points", "output_points", "use_score", "k", "norm", "score_edge_channels",
                                    "score_embed", "score_head", "sa", "sa_global", "code_dim", "num_seeds",
                                    "seed_channels", "ratios", "up_channels", "offset_scale")}
FIRST["input_seeds"] = 0


def test_presets_are_configs_of_their_decoder():
    assert {name: type(c) for name, c in PRESETS.items()} == {"paper": GlobalConfig, "small": GlobalConfig,
                                                            "surface": LocalConfig, "surface_far": LocalConfig}
    shared = {f.name for f in dataclasses.fields(ModelConfig)}
    glob, loc = ({f.name for f in dataclasses.fields(c)} - shared for c in (GlobalConfig, LocalConfig))
    assert {"ratios", "sa", "num_seeds", "use_score"} <= glob and {"children", "keep_threshold"} <= loc
    assert glob & loc == {"up_channels"}   # the decoder's width: the upsampling blocks', the offset head's
    with pytest.raises(TypeError, match="GlobalConfig or a LocalConfig"):
        ModelConfig()


def test_a_field_of_the_other_decoder_is_an_error_not_ignored():
    with pytest.raises(ValueError, match="ratios is not a field of the local decoder's config"):
        preset("surface", ratios=(2, 2, 2))
    with pytest.raises(ValueError, match="children, keep_threshold are not fields of the global decoder's config"):
        preset("small", children=4, keep_threshold=0.6)
    # output_points re-derives the upsampling ratios of the global decoder only
    assert preset("paper", output_points=4096).ratios == (4, 4, 4)
    assert preset("surface", output_points=2048).output_points == 2048


def test_the_network_class_follows_the_config():
    glob, loc = MilliPCD(preset("small", **TINY_MILLIPCD)), MilliPCD(preset("surface", children=4, output_points=128))
    assert type(glob) is GlobalMilliPCD and type(loc) is LocalMilliPCD and isinstance(loc, MilliPCD)
    assert not hasattr(loc, "extractor") and loc.score is not None
    assert {k.split(".")[0] for k in loc.state_dict()} == {"score", "offsets"}
    with pytest.raises(TypeError, match="needs a LocalConfig"):
        LocalMilliPCD(preset("small"))
    with pytest.raises(TypeError, match="GlobalConfig or LocalConfig"):
        MilliPCD({"decoder": "local"})


def test_stored_dict_names_its_decoder_and_only_its_fields(tmp_path):
    net = MilliPCD(preset("surface", children=4, output_points=128, input_points=64))
    save_checkpoint(tmp_path / "c.pt", net)
    stored = torch.load(tmp_path / "c.pt", weights_only=True)["model_config"]
    assert stored["decoder"] == "local" and "ratios" not in stored and "children" in stored
    model, cfg = load_checkpoint(tmp_path / "c.pt")
    assert type(model) is LocalMilliPCD and cfg == net.config
    with pytest.raises(ValueError, match="a local decoder's config, not a global one"):
        GlobalConfig.from_dict(stored)
    with pytest.raises(ValueError, match=r"unknown fields \['nosuch'\]"):
        ModelConfig.from_dict({**stored, "nosuch": 1})


@pytest.mark.parametrize("stored, cls, frame", [(OLD_GLOBAL, GlobalMilliPCD, "sensor"),
                                                (OLD_LOCAL, LocalMilliPCD, "sensor"),
                                                (FIRST, GlobalMilliPCD, "centroid")])
def test_checkpoints_of_older_config_versions_load_into_their_class(tmp_path, stored, cls, frame):
    """A checkpoint whose config is an older version (weights written by the network it describes) loads into
    the right class with the same weights, the fields of the other decoder dropped."""
    cfg = ModelConfig.from_dict(stored)
    torch.manual_seed(0)
    net = MilliPCD(cfg)
    torch.save({"format": "millipcd-checkpoint", "version": 1, "model_config": stored, "model": net.state_dict()},
               tmp_path / "old.pt")
    model, loaded = load_checkpoint(tmp_path / "old.pt")
    assert type(model) is cls and loaded == cfg and loaded.frame == frame
    assert not {"children", "keep_threshold"} & set(loaded.to_dict()) if cls is GlobalMilliPCD else \
        not {"ratios", "sa", "use_score"} & set(loaded.to_dict())
    x = torch.randn(1, 64, 3)
    with torch.no_grad():
        assert torch.equal(model(x)["dense"], net.eval()(x)["dense"])


def test_the_shipped_weights_load_as_the_local_network():
    from millipcd.weights import default_checkpoint

    model, cfg = load_checkpoint(default_checkpoint())
    assert type(model) is LocalMilliPCD and type(cfg) is LocalConfig and cfg == preset("surface_far")

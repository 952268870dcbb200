"""The network's configuration, torch-free (the CLI lists its fields): :class:`ModelConfig` (what both
decoders share: input and output sizes, the input frame, the score predictor's EdgeConv encoder),
:class:`GlobalConfig` (the paper's decoder: a shape code -> seeds -> upsampling blocks) and
:class:`LocalConfig` (the local surface decoder, :mod:`millipcd.model.local`), and the presets. The networks
they build: :mod:`millipcd.model.network`.

A config is stored in every checkpoint as ``to_dict()``: its fields and ``decoder`` ("global" or "local"),
which :meth:`ModelConfig.from_dict` reads back into the right class.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import ClassVar

FRAMES = ("sensor", "centroid")   # the network input frames of millipcd.model.network.normalise


def _tuples(x):
    """JSON lists back to the tuples the configs hold (nested: ``sa``)."""
    return tuple(_tuples(v) for v in x) if isinstance(x, (list, tuple)) else x


@dataclass
class ModelConfig:
    """What both decoders share (stored in every checkpoint; build one of its subclasses, :class:`GlobalConfig`
    or :class:`LocalConfig`). The score predictor (EdgeConv layers ``score_edge_channels`` on a kNN graph of
    ``k`` neighbours, a global embedding ``score_embed``, a head ``score_head``) is also the local decoder's
    encoder."""

    decoder: ClassVar[str]
    input_points: int = 1024
    output_points: int = 2048
    k: int = 16
    norm: str = "none"                   # "batch" for BatchNorm after each layer
    score_edge_channels: tuple = (64, 64, 128, 256)
    score_embed: int = 512
    score_head: tuple = (256, 128)
    # Input frame of the network (see normalise): "sensor" keeps the patch frame's origin (the mean radar
    # position) and metric scale, "centroid" centres on the input mean and scales to unit RMS radius
    # (weights version 0.1.0; it learned a blob around the input centroid, MODEL_CARD.md).
    frame: str = "sensor"
    frame_scale: float = 3.0             # [m] per normalised unit in the "sensor" frame
    dynamic_graph: bool = True           # False: every EdgeConv layer on the xyz neighbours (static graph)
    # The score predictor also sees each point's log intensity relative to its cloud's median (multipath
    # ghosts are weaker than the surface returns they mirror); the intensity goes in beside the points.
    use_intensity: bool = False

    def __post_init__(self):
        if type(self) is ModelConfig:
            raise TypeError("ModelConfig holds what the decoders share: build a GlobalConfig or a LocalConfig")
        if self.frame not in FRAMES:
            raise ValueError(f"model config: frame {self.frame!r} is not one of {list(FRAMES)}")
        if not self.frame_scale > 0:
            raise ValueError(f"model config: frame_scale must be > 0, got {self.frame_scale}")

    def to_dict(self) -> dict:
        """Plain JSON-able dict: ``decoder`` and every field."""
        return {"decoder": self.decoder, **dataclasses.asdict(self)}

    def replace(self, **fields) -> "ModelConfig":
        """A copy with ``fields`` replaced (lists become tuples); a field this decoder lacks is a ValueError."""
        own = [f.name for f in dataclasses.fields(self)]
        wrong = [name for name in fields if name not in own]
        if wrong:
            verb = "is not a field" if len(wrong) == 1 else "are not fields"
            raise ValueError(f"model config: {', '.join(wrong)} {verb} of the {self.decoder} decoder's config "
                             f"({type(self).__name__}: {', '.join(own)})")
        return dataclasses.replace(self, **{k: _tuples(v) for k, v in fields.items()})

    @classmethod
    def from_dict(cls, d: dict) -> "ModelConfig":
        """A config from ``to_dict()`` of any version: the class from ``decoder`` (none: "global", the only
        decoder before there were two; on a subclass, its own), missing fields at their defaults (a missing
        ``frame`` is "centroid", which configs saved before the field existed used). Configs saved when one
        class held both decoders store the other decoder's fields too: those are dropped, unknown ones are an
        error."""
        d = dict(d)
        decoder = d.pop("decoder", None) or (cls.decoder if cls is not ModelConfig else "global")
        if decoder not in CONFIGS:
            raise ValueError(f"model config: decoder {decoder!r} is not one of {list(CONFIGS)}")
        target = CONFIGS[decoder]
        if cls is not ModelConfig and target is not cls:
            raise ValueError(f"model config: a {decoder} decoder's config, not a {cls.decoder} one")
        names = {f.name for f in dataclasses.fields(target)}
        known = set().union(*({f.name for f in dataclasses.fields(c)} for c in CONFIGS.values()))
        unknown = set(d) - known
        if unknown:
            raise ValueError(f"model config: unknown fields {sorted(unknown)}")
        d = {"frame": "centroid", **{k: v for k, v in d.items() if k in names}}
        return target(**{k: _tuples(v) for k, v in d.items()})


@dataclass
class GlobalConfig(ModelConfig):
    """The paper's decoder (:class:`millipcd.model.network.GlobalMilliPCD`): score predictor -> feature
    extractor -> a shape code -> seeds -> upsampling blocks.

    ``sa`` levels are ``(npoint, radius, nsample, channels)`` with radii in normalised units (see
    :func:`~millipcd.model.network.normalise`: metres / ``frame_scale`` in the default ``"sensor"`` frame).
    ``num_seeds · prod(ratios) == output_points``.
    """

    decoder: ClassVar[str] = "global"
    use_score: bool = True               # False: the ablation without the score predictor (Fig. 12)
    sa: tuple = ((512, 0.2, 32, (64, 64, 128)), (128, 0.4, 32, (128, 128, 256)))
    sa_global: tuple = (256, 512)
    code_dim: int = 512
    num_seeds: int = 64
    # Of the num_seeds seeds, how many are input points (SnowflakeNet's merge of generated seeds with the
    # partial input): the most confident ones, spread by FPS. 0 = all generated from the code (the paper's
    # Table 3). A global code cannot carry where 1024 points lie; input seeds keep that detail.
    input_seeds: int = 0
    seed_channels: int = 128
    ratios: tuple = (2, 4, 4)
    up_channels: int = 128               # channels of the upsampling blocks
    offset_scale: float = 0.5            # first block's offset bound; halves at each later block

    def __post_init__(self):
        super().__post_init__()
        if not 0 <= self.input_seeds < self.num_seeds:
            raise ValueError(f"model config: input_seeds {self.input_seeds} must be in [0, num_seeds "
                             f"{self.num_seeds})")
        if self.num_seeds * math.prod(self.ratios) != self.output_points:
            raise ValueError(f"model config: num_seeds {self.num_seeds} x ratios {list(self.ratios)} "
                             f"!= output_points {self.output_points}")


@dataclass
class LocalConfig(ModelConfig):
    """The local surface decoder (:class:`millipcd.model.network.LocalMilliPCD`, :mod:`millipcd.model.local`):
    each coarse point scores itself and grows ``children`` points within ``child_offset`` [m]; the output is
    the children of the confident points (score >= ``keep_threshold`` at inference; the
    ``output_points // children`` highest-scoring ones in training). It always has the score predictor."""

    decoder: ClassVar[str] = "local"
    up_channels: int = 128               # hidden channels of the child-offset head
    children: int = 8
    child_offset: float = 0.3            # [m] bound of each horizontal offset coordinate
    child_reach_z: float = 0.3           # [m] bound of the vertical offset coordinate
    # The last `far_children` of the children reach `far_offset` [m] horizontally and `far_reach_z` vertically
    # (floors and ceilings, which the radar barely sees, lie further from any echo than walls do).
    far_children: int = 0
    far_offset: float = 2.0
    far_reach_z: float = 2.5
    # inference keeps the far children of the points scoring at least far_keep_threshold (None: keep_threshold),
    # the near ones of those scoring at least keep_threshold: a far child is the guess that costs precision
    far_keep_threshold: float | None = None
    surface_distance: float = 0.2        # [m] a point "on a surface" for the score target
    # Every child also scores itself (within surface_distance of a surface?); inference keeps the children
    # scoring at least child_keep_threshold (None: keep_threshold) of the confident points.
    child_scores: bool = False
    child_keep_threshold: float | None = None
    keep_threshold: float = 0.5

    def __post_init__(self):
        super().__post_init__()
        if not 0 <= self.far_children <= self.children:
            raise ValueError(f"model config: far_children {self.far_children} must be in [0, children "
                             f"{self.children}]")
        if self.children < 1 or self.output_points % self.children:
            raise ValueError(f"model config: output_points {self.output_points} is not a multiple of "
                             f"children {self.children}")
        if not (self.child_offset > 0 and self.child_reach_z > 0 and self.surface_distance > 0
                and 0 < self.keep_threshold < 1):
            raise ValueError("model config: child_offset, child_reach_z and surface_distance must be "
                             "> 0 m and keep_threshold in (0, 1)")
        for name in ("child_keep_threshold", "far_keep_threshold"):
            v = getattr(self, name)
            if v is not None and not 0 < v < 1:
                raise ValueError(f"model config: {name} {v} must be in (0, 1)")


CONFIGS: dict[str, type[ModelConfig]] = {"global": GlobalConfig, "local": LocalConfig}   # decoder -> its config
DECODERS = tuple(CONFIGS)


def upsampling_ratios(output_points: int, num_seeds: int) -> tuple[int, int, int]:
    """Three power-of-two ratios with product ``output_points / num_seeds``, small ones first:
    64 seeds → 1024: [2, 2, 4], 2048: [2, 4, 4], 4096: [4, 4, 4] (paper Section 6.2.1)."""
    r = output_points // num_seeds
    if r * num_seeds != output_points or r < 1 or r & (r - 1):
        raise ValueError(f"output_points {output_points} is not num_seeds {num_seeds} times a power of two")
    ratios = [1, 1, 1]
    for i in range(int(math.log2(r))):
        ratios[2 - i % 3] *= 2
    return tuple(ratios)


_SURFACE = LocalConfig(
    input_points=2048, output_points=4096, k=16, score_edge_channels=(64, 64, 128), score_embed=256,
    score_head=(128,), up_channels=128, children=16, child_offset=0.8, child_reach_z=1.5,
    dynamic_graph=False, use_intensity=True)

PRESETS: dict[str, ModelConfig] = {
    # The paper's network (input 1024, output 2048, Tables 1-4 widths, all seeds generated): ~6 M parameters.
    # It takes the patch in the sensor frame; frame="centroid" is the other choice (see normalise).
    "paper": GlobalConfig(),
    # CPU- and test-sized: input 256, output 512, checkpoint with Adam state ~3 MB; half the seeds taken from
    # the input (with 70-200 training patches, seeds generated from the code alone stay a blob).
    "small": GlobalConfig(
        input_points=256, output_points=512, k=16,
        score_edge_channels=(32, 32, 64), score_embed=128, score_head=(64,),
        sa=((128, 0.25, 16, (32, 32, 64)), (32, 0.5, 16, (64, 64, 128))), sa_global=(128,),
        code_dim=128, num_seeds=32, input_seeds=16, seed_channels=32, ratios=(2, 2, 4), up_channels=48),
    # The local surface decoder (millipcd.model.local): the score predictor's EdgeConv features (on a
    # static xyz graph, with each point's relative log intensity) grow 16 children within 0.8 m
    # horizontally and 1.5 m vertically of every confident coarse point. The shipped architecture of weights
    # 0.3.0 and 0.4.0 (MODEL_CARD.md has the variants measured against it).
    "surface": _SURFACE,
    # The shipped weights 0.5.0: the same with 16 more children that reach ±2.0 m x ±2.5 m (walls, floor and
    # ceiling further from an echo), kept from a score of 0.7 (training selects parents by rank, so the
    # threshold changes inference and validation only; at 0.5 the far children cost up to 0.10 of precision).
    "surface_far": dataclasses.replace(_SURFACE, children=32, far_children=16, keep_threshold=0.5),
}


def preset(name: str, **overrides) -> ModelConfig:
    """A copy of ``PRESETS[name]`` with fields replaced (:meth:`ModelConfig.replace`: a field of the other
    decoder is an error); for the global decoder ``output_points`` alone re-derives ``ratios``."""
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r} (expected one of {sorted(PRESETS)})")
    base = PRESETS[name]
    if isinstance(base, GlobalConfig) and "output_points" in overrides and "ratios" not in overrides:
        overrides["ratios"] = upsampling_ratios(overrides["output_points"],
                                                overrides.get("num_seeds", base.num_seeds))
    return base.replace(**overrides)

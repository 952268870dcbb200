"""The full MilliPCD network (paper Fig. 4) and its configuration presets."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from millipcd.model.extractor import FeatureExtractor
from millipcd.model.generator import SeedGenerator, UpsamplingBlock
from millipcd.model.local import ChildOffsets, children_of, select_parents
from millipcd.model.ops import farthest_point_sample, index_points
from millipcd.model.score import ScorePredictor


FRAMES = ("sensor", "centroid")   # the network input frames of normalise()
DECODERS = ("global", "local")    # the paper's seeds-and-upsampling decoder; the local surface decoder


@dataclass
class ModelConfig:
    """Everything needed to rebuild a :class:`MilliPCD` (stored in every checkpoint).

    ``sa`` levels are ``(npoint, radius, nsample, channels)`` with radii in normalised units (see
    :func:`normalise`: metres / ``frame_scale`` in the default ``"sensor"`` frame).
    ``num_seeds · prod(ratios) == output_points``.
    """

    input_points: int = 1024
    output_points: int = 2048
    use_score: bool = True               # False: the ablation without the score predictor (Fig. 12)
    k: int = 16
    norm: str = "none"                   # "batch" for BatchNorm after each layer
    score_edge_channels: tuple = (64, 64, 128, 256)
    score_embed: int = 512
    score_head: tuple = (256, 128)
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
    up_channels: int = 128
    offset_scale: float = 0.5            # first block's offset bound; halves at each later block
    # Input frame of the network (see normalise): "sensor" keeps the patch frame's origin (the mean radar
    # position) and metric scale, "centroid" centres on the input mean and scales to unit RMS radius
    # (weights version 0.1.0; it learned a blob around the input centroid, MODEL_CARD.md).
    frame: str = "sensor"
    frame_scale: float = 3.0             # [m] per normalised unit in the "sensor" frame
    # "global": the paper's decoder (a shape code -> seeds -> upsampling blocks). "local": millipcd.model.local:
    # each coarse point scores itself and grows `children` points within `child_offset` [m]; the output is
    # the children of the confident points (score >= keep_threshold at inference; the output_points //
    # children highest-scoring ones in training). sa, code, seed and up fields are unused there.
    decoder: str = "global"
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
    surface_distance: float = 0.2        # [m] a point "on a surface" for the local decoder's score target
    # Every child also scores itself (within surface_distance of a surface?); inference keeps the children
    # scoring at least child_keep_threshold (None: keep_threshold) of the confident points.
    child_scores: bool = False
    child_keep_threshold: float | None = None
    keep_threshold: float = 0.5
    dynamic_graph: bool = True           # False: every EdgeConv layer on the xyz neighbours (static graph)
    # The score predictor also sees each point's log intensity relative to its cloud's median (multipath
    # ghosts are weaker than the surface returns they mirror); the intensity goes in beside the points.
    use_intensity: bool = False

    def __post_init__(self):
        if self.decoder not in DECODERS:
            raise ValueError(f"model config: decoder {self.decoder!r} is not one of {list(DECODERS)}")
        if self.decoder == "local":
            self.ratios = type(self).ratios   # the paper decoder's upsampling ratios mean nothing here
            if not self.use_score:
                raise ValueError("model config: the local decoder needs the score predictor (use_score)")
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
        if self.frame not in FRAMES:
            raise ValueError(f"model config: frame {self.frame!r} is not one of {list(FRAMES)}")
        if not self.frame_scale > 0:
            raise ValueError(f"model config: frame_scale must be > 0, got {self.frame_scale}")
        if not 0 <= self.input_seeds < self.num_seeds:
            raise ValueError(f"model config: input_seeds {self.input_seeds} must be in [0, num_seeds "
                             f"{self.num_seeds})")
        if self.decoder == "global" and self.num_seeds * math.prod(self.ratios) != self.output_points:
            raise ValueError(f"model config: num_seeds {self.num_seeds} x ratios {list(self.ratios)} "
                             f"!= output_points {self.output_points}")

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "ModelConfig":
        def tup(x):
            return tuple(tup(v) for v in x) if isinstance(x, (list, tuple)) else x
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(d) - names
        if unknown:
            raise ValueError(f"model config: unknown fields {sorted(unknown)}")
        d = {"frame": "centroid", **d}   # configs saved before the field existed used the centroid frame
        return cls(**{k: tup(v) for k, v in d.items()})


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


_SURFACE = ModelConfig(
    input_points=2048, output_points=4096, k=16, score_edge_channels=(64, 64, 128), score_embed=256,
    score_head=(128,), up_channels=128, decoder="local", children=16, child_offset=0.8, child_reach_z=1.5,
    dynamic_graph=False, use_intensity=True)

PRESETS: dict[str, ModelConfig] = {
    # The paper's network (input 1024, output 2048, Tables 1-4 widths, all seeds generated): ~6 M parameters.
    # It takes the patch in the sensor frame; frame="centroid" is the other choice (see normalise).
    "paper": ModelConfig(),
    # CPU- and test-sized: input 256, output 512, checkpoint with Adam state ~3 MB; half the seeds taken from
    # the input (with 70-200 training patches, seeds generated from the code alone stay a blob).
    "small": ModelConfig(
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
    """A copy of ``PRESETS[name]`` with fields replaced; ``output_points`` alone re-derives ``ratios``."""
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r} (expected one of {sorted(PRESETS)})")
    base = PRESETS[name].to_dict()
    if "output_points" in overrides and "ratios" not in overrides:
        overrides["ratios"] = upsampling_ratios(overrides["output_points"],
                                                overrides.get("num_seeds", base["num_seeds"]))
    base.update(overrides)
    return ModelConfig.from_dict(base)


def normalise(points: torch.Tensor, frame: str = "centroid", frame_scale: float = 3.0
              ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The network's input frame for ``points [B, N, 3]`` (m, patch frame: origin at the mean radar position
    of the patch, z up).

    ``"sensor"``: divide by ``frame_scale`` [m] and keep the origin. Where the radar stood and how far the
    floor is below it are what tell a wall from a multipath ghost; both survive. ``"centroid"``: centre on
    the mean and scale to unit RMS radius (RMS, not max, so that a few far outliers do not shrink the
    shape). Radar clouds' means and radii move with their ghosts, so in this frame the sensor's position
    and the room's metric size are lost; kept for the DeepPoint baseline and 0.1.0 weights.

    Returns ``(normalised [B, N, 3], centre [B, 1, 3] m, scale [B, 1, 1] m)`` with
    ``points = normalised · scale + centre``.
    """
    if frame == "sensor":
        centre = points.new_zeros(points.shape[0], 1, 3)
        scale = points.new_full((points.shape[0], 1, 1), float(frame_scale))
        return points / scale, centre, scale
    if frame != "centroid":
        raise ValueError(f"unknown frame {frame!r} (expected one of {list(FRAMES)})")
    centre = points.mean(dim=1, keepdim=True)
    scale = ((points - centre) ** 2).sum(-1).mean(1).sqrt().clamp_min(1e-3)[:, None, None]
    return (points - centre) / scale, centre, scale


def relative_log_intensity(intensity: torch.Tensor) -> torch.Tensor:
    """``[B, N]`` → ``log10(intensity / median of its cloud)`` ``[B, N]`` (0 for the median point; a factor
    of 10 is ±1), so the network sees reflectivity contrasts, not the capture's absolute scale."""
    i = intensity.clamp_min(1e-30)
    return torch.log10(i / i.median(dim=1, keepdim=True).values)


def as_point_batch(points) -> tuple[torch.Tensor, bool, bool]:
    """``points [B, N, 3]`` or ``[N, 3]`` (numpy or torch) -> (tensor [B, N, 3], was it [N, 3], was it numpy);
    a one-line ValueError for other shapes or N = 0. Shared by the models' ``reconstruct``."""
    is_numpy = isinstance(points, np.ndarray)
    pts = torch.as_tensor(np.asarray(points, dtype=np.float32) if is_numpy else points)
    single = pts.dim() == 2
    if single:
        pts = pts[None]
    if pts.dim() != 3 or pts.shape[-1] != 3 or pts.shape[1] == 0:
        raise ValueError(f"reconstruct: points must be [B, N, 3] or [N, 3] with N > 0, got {list(pts.shape)}")
    return pts, single, is_numpy


def select_input_seeds(x: torch.Tensor, score: torch.Tensor | None, n: int) -> torch.Tensor:
    """``n`` seeds ``[B, n, 3]`` from the input ``x [B, N, 3]``: farthest point sampling among the ``2n``
    highest-scoring points (``score [B, N]``), or among all points without a score predictor. The
    confidence cut keeps multipath ghosts out; FPS spreads the seeds over the surfaces that remain.
    No gradient flows into the choice (the seeds are input points)."""
    with torch.no_grad():
        cand = x if score is None else index_points(x, score.topk(min(2 * n, x.shape[1]), dim=1).indices)
        return index_points(cand, farthest_point_sample(cand, n))


class MilliPCD(nn.Module):
    """Noise-Aware Shape Reconstructor: score predictor → feature extractor → seeds → upsampling.

    ``forward(points float [B, N, 3] m) -> dict``: ``score [B, N]`` (None without the score predictor),
    ``seeds [B, S, 3]`` m, ``stages`` list of ``[B, S·r1·…·ri, 3]`` m, ``dense [B, N_out, 3]`` m.
    Coordinates go in and out in metres in the input's frame; normalisation is internal.
    """

    def __init__(self, config: ModelConfig):
        super().__init__()
        self.config = c = config
        self.score = (ScorePredictor(c.score_edge_channels, c.score_embed, c.score_head, c.k, c.norm,
                                     c.dynamic_graph, 1 if c.use_intensity else 0) if c.use_score else None)
        if c.decoder == "local":
            unit = c.frame_scale if c.frame == "sensor" else 1.0
            self.offsets = ChildOffsets(sum(c.score_edge_channels), c.score_embed, c.up_channels, c.children,
                                        [[c.child_offset / unit] * 2 + [c.child_reach_z / unit]] * (c.children - c.far_children)
                                        + [[c.far_offset / unit] * 2 + [c.far_reach_z / unit]] * c.far_children,
                                        scores=c.child_scores)
            self.extractor = self.seed = None
            self.ups = nn.ModuleList()
            return
        self.extractor = FeatureExtractor(c.sa, c.sa_global, c.code_dim, 1 if c.use_score else 0, c.norm)
        self.seed = SeedGenerator(c.code_dim, c.num_seeds - c.input_seeds, c.seed_channels, c.norm)
        self.ups = nn.ModuleList()
        prev = c.seed_channels
        for i, r in enumerate(c.ratios):
            self.ups.append(UpsamplingBlock(c.code_dim, c.up_channels, r, c.k, prev,
                                            c.offset_scale / 2 ** i, c.norm))
            prev = c.up_channels

    def forward(self, points: torch.Tensor, intensity: torch.Tensor | None = None) -> dict:
        """``points [B, N, 3]`` m; ``intensity [B, N]`` (linear, any scale: only ratios within a cloud count),
        used when ``config.use_intensity`` (then required) and ignored otherwise."""
        if points.dim() != 3 or points.shape[-1] != 3:
            raise ValueError(f"points must be [B, N, 3], got {list(points.shape)}")
        extra = None
        if self.config.use_intensity:
            if intensity is None or intensity.shape != points.shape[:2]:
                raise ValueError(f"this model needs the points' intensity [B, N] = {list(points.shape[:2])}")
            extra = relative_log_intensity(intensity)[..., None]
        x, centre, scale = normalise(points, self.config.frame, self.config.frame_scale)
        if self.config.decoder == "local":
            return self._forward_local(x, centre, scale, extra)
        score = self.score(x, extra) if self.score is not None else None
        code = self.extractor(x, score)
        xyz, feats = self.seed(code)
        if self.config.input_seeds:
            picked = select_input_seeds(x, score, self.config.input_seeds)
            xyz = torch.cat([xyz, picked], dim=1)
            feats = torch.cat([feats, feats.new_zeros(*picked.shape[:2], feats.shape[-1])], dim=1)
        seeds, stages = xyz, []
        for up in self.ups:
            xyz, feats = up(xyz, code, feats)
            stages.append(xyz * scale + centre)
        return {"score": score, "seeds": seeds * scale + centre, "stages": stages, "dense": stages[-1]}

    def _forward_local(self, x, centre, scale, extra=None) -> dict:
        """The local decoder; adds ``children [B, N, r, 3]`` m (every input point's children) to the dict."""
        local, glob = self.score.features(x, extra)
        score = self.score.head_score(local, glob)
        offsets, child_score = self.offsets(local, glob)
        children = x[:, :, None, :] + offsets
        idx = select_parents(score, self.config.output_points // self.config.children)
        dense = children_of(children, idx) * scale + centre
        out = {"score": score, "seeds": index_points(x, idx) * scale + centre, "stages": [dense],
               "dense": dense, "children": children * scale[..., None] + centre[:, :, None, :]}
        if child_score is not None:
            out["child_score"] = child_score
        return out

    @torch.no_grad()
    def surface_points(self, points: torch.Tensor, threshold: float | None = None,
                       intensity: torch.Tensor | None = None, out: dict | None = None) -> list[torch.Tensor]:
        """Local decoder, inference: for each cloud of ``points [B, N, 3]`` (m) the children of its distinct
        input points whose score is at least ``threshold`` (default ``config.keep_threshold``, and for the far
        children ``config.far_keep_threshold`` when set), ``[n_b, 3]``
        m each (a cloud can keep none). Eval mode is the caller's business. ``out``: this model's forward
        output for these points when the caller has it already."""
        out = self(points, intensity) if out is None else out
        thr = self.config.keep_threshold if threshold is None else threshold
        clouds = []
        far_thr = self.config.far_keep_threshold   # an explicit threshold is the one for every child
        far_thr = thr if far_thr is None or threshold is not None else far_thr
        r, r_far = self.config.children, self.config.far_children
        for b in range(points.shape[0]):
            score = out["score"][b]
            # an input sampled with replacement repeats points: their children are the same, keep one copy
            _, first = np.unique(points[b].cpu().numpy(), axis=0, return_index=True)
            distinct = torch.zeros_like(score, dtype=torch.bool)
            distinct[torch.as_tensor(first, device=score.device)] = True
            parent = distinct & (score >= min(thr, far_thr))
            kids = out["children"][b][parent]                                              # [n, r, 3]
            keep = torch.ones(kids.shape[:2], dtype=torch.bool, device=kids.device)        # [n, r]
            keep[:, :r - r_far] &= (score[parent] >= thr)[:, None]
            keep[:, r - r_far:] &= (score[parent] >= far_thr)[:, None]
            if "child_score" in out:
                child_thr = thr if self.config.child_keep_threshold is None else self.config.child_keep_threshold
                keep &= out["child_score"][b][parent] >= child_thr
            clouds.append(kids[keep])
        return clouds

    @torch.no_grad()
    def reconstruct(self, points, seed: int = 0, intensity=None):
        """Inference: coarse ``points [B, N, 3]`` or ``[N, 3]`` (m, torch or numpy) → dense
        ``[B, N_out, 3]`` or ``[N_out, 3]``, same type as the input (numpy comes back float32).

        Clouds whose N differs from ``config.input_points`` are resampled to it (without replacement
        when N is larger, with replacement when smaller), seeded by ``seed``. Runs in eval mode on the
        model's device and restores the previous mode. The local decoder's output has a size of its own
        per cloud (:meth:`surface_points`): it returns a list of ``[n_b, 3]`` (a one-element list's item
        for an ``[N, 3]`` input).
        """
        pts, single, is_numpy = as_point_batch(points)
        inten = None
        if intensity is not None:
            inten = torch.as_tensor(np.asarray(intensity, np.float32) if isinstance(intensity, np.ndarray)
                                    else intensity).reshape(pts.shape[:2])
        n, want = pts.shape[1], self.config.input_points
        if n != want:
            g = torch.Generator().manual_seed(seed)
            idx = torch.randperm(n, generator=g)[:want] if n > want else torch.randint(n, (want,), generator=g)
            pts = pts[:, idx]
            inten = None if inten is None else inten[:, idx]
        device = next(self.parameters()).device
        was_training = self.training
        self.eval()
        try:
            x = pts.to(device=device, dtype=torch.float32)
            inten = None if inten is None else inten.to(device=device, dtype=torch.float32)
            dense = (self.surface_points(x, intensity=inten) if self.config.decoder == "local"
                     else self(x, inten)["dense"])
        finally:
            self.train(was_training)
        if self.config.decoder == "local":
            dense = [d.cpu().numpy() if is_numpy else d.to(points.device) for d in dense]
            return dense[0] if single else dense
        out = dense[0] if single else dense
        return out.cpu().numpy() if is_numpy else out.to(points.device)

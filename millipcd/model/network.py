"""The MilliPCD network (paper Fig. 4): :class:`MilliPCD`, what both decoders share (input checks and frame,
the score predictor, ``reconstruct``), and one class per decoder, each built from its own config
(:mod:`millipcd.model_config`): :class:`GlobalMilliPCD` (the paper's decoder, :class:`GlobalConfig`) and
:class:`LocalMilliPCD` (the local surface decoder, :class:`LocalConfig`, blocks in :mod:`millipcd.model.local`).
``MilliPCD(config)`` builds the class of ``config.decoder``."""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from millipcd.model_config import FRAMES, PRESETS, GlobalConfig, LocalConfig, ModelConfig, preset  # noqa: F401 (API)
from millipcd.model.extractor import FeatureExtractor
from millipcd.model.generator import SeedGenerator, UpsamplingBlock
from millipcd.model.local import ChildOffsets, children_of, select_parents
from millipcd.model.ops import farthest_point_sample, index_points
from millipcd.model.score import ScorePredictor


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
    """Noise-Aware Shape Reconstructor, what both decoders share. ``MilliPCD(config)`` builds the network of
    ``config``'s decoder (:class:`GlobalMilliPCD` or :class:`LocalMilliPCD`; ``isinstance(net, MilliPCD)``).

    ``forward(points float [B, N, 3] m, intensity [B, N] | None) -> dict``: ``score [B, N]`` (None without the
    score predictor), ``seeds [B, S, 3]`` m, ``stages`` list of ``[B, ·, 3]`` m, ``dense [B, N_out, 3]`` m, and
    what the decoder adds. Coordinates go in and out in metres in the input's frame; normalisation is internal.
    """

    config: ModelConfig

    def __new__(cls, config: ModelConfig | None = None, *args, **kwargs):
        if cls is MilliPCD:
            if not isinstance(config, ModelConfig):
                raise TypeError(f"MilliPCD(config): a GlobalConfig or LocalConfig, got {type(config).__name__}")
            cls = NETWORKS[config.decoder]
        return super().__new__(cls)

    config_type: type = ModelConfig   # each decoder's own config class

    def __init__(self, config: ModelConfig):
        if not isinstance(config, self.config_type):
            raise TypeError(f"{type(self).__name__} needs a {self.config_type.__name__}, got {type(config).__name__}")
        super().__init__()
        self.config = config

    def _score_predictor(self) -> ScorePredictor:
        c = self.config
        return ScorePredictor(c.score_edge_channels, c.score_embed, c.score_head, c.k, c.norm, c.dynamic_graph,
                              1 if c.use_intensity else 0)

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
        return self.decode(x, centre, scale, extra)

    def decode(self, x: torch.Tensor, centre: torch.Tensor, scale: torch.Tensor, extra: torch.Tensor | None) -> dict:
        """The decoder's forward on ``x [B, N, 3]`` normalised (``points = x · scale + centre``), ``extra
        [B, N, 1]`` the relative log intensity or None; returns :meth:`forward`'s dict (metres)."""
        raise NotImplementedError

    @torch.no_grad()
    def kept_points(self, points: torch.Tensor, intensity: torch.Tensor | None = None, out: dict | None = None):
        """What :meth:`reconstruct` returns for ``points [B, config.input_points, 3]`` m (torch, on the model's
        device; eval mode is the caller's business): ``[B, N_out, 3]``, or a list of ``[n_b, 3]`` for a decoder
        whose output size varies by cloud. ``out``: this model's forward output for these points, if at hand."""
        raise NotImplementedError

    @torch.no_grad()
    def reconstruct(self, points, seed: int = 0, intensity=None):
        """Inference: coarse ``points [B, N, 3]`` or ``[N, 3]`` (m, torch or numpy) → dense
        ``[B, N_out, 3]`` or ``[N_out, 3]``, same type as the input (numpy comes back float32).

        Clouds whose N differs from ``config.input_points`` are resampled to it (without replacement
        when N is larger, with replacement when smaller), seeded by ``seed``. Runs in eval mode on the
        model's device and restores the previous mode. The local decoder's output has a size of its own
        per cloud (:meth:`LocalMilliPCD.surface_points`): it returns a list of ``[n_b, 3]`` (a one-element
        list's item for an ``[N, 3]`` input).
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
            dense = self.kept_points(x, inten)
        finally:
            self.train(was_training)

        def back(t):
            return t.cpu().numpy() if is_numpy else t.to(points.device)
        if isinstance(dense, list):
            dense = [back(d) for d in dense]
            return dense[0] if single else dense
        return back(dense[0] if single else dense)


class GlobalMilliPCD(MilliPCD):
    """The paper's decoder: score predictor → feature extractor → a shape code → seeds → upsampling blocks.
    ``forward`` gives ``score``, ``seeds [B, num_seeds, 3]``, ``stages`` (one per block, ``[B, S·r1·…·ri, 3]``)
    and ``dense = stages[-1]``."""

    config: GlobalConfig
    config_type = GlobalConfig

    def __init__(self, config: GlobalConfig):
        super().__init__(config)
        c = config
        self.score = self._score_predictor() if c.use_score else None
        self.extractor = FeatureExtractor(c.sa, c.sa_global, c.code_dim, 1 if c.use_score else 0, c.norm)
        self.seed = SeedGenerator(c.code_dim, c.num_seeds - c.input_seeds, c.seed_channels, c.norm)
        self.ups = nn.ModuleList()
        prev = c.seed_channels
        for i, r in enumerate(c.ratios):
            self.ups.append(UpsamplingBlock(c.code_dim, c.up_channels, r, c.k, prev,
                                            c.offset_scale / 2 ** i, c.norm))
            prev = c.up_channels

    def decode(self, x, centre, scale, extra) -> dict:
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

    @torch.no_grad()
    def kept_points(self, points, intensity=None, out=None) -> torch.Tensor:
        return (self(points, intensity) if out is None else out)["dense"]


class LocalMilliPCD(MilliPCD):
    """The local surface decoder (:mod:`millipcd.model.local`): the score predictor's per-point features and
    global code give every coarse point its score and ``children`` offsets. ``forward`` gives ``score``,
    ``children [B, N, r, 3]`` m (every input point's), ``seeds`` (the ``output_points // children``
    highest-scoring points), ``dense`` (their children, ``[B, output_points, 3]``), ``stages = [dense]`` and
    with child scores ``child_score [B, N, r]``."""

    config: LocalConfig
    config_type = LocalConfig

    def __init__(self, config: LocalConfig):
        super().__init__(config)
        c = config
        self.score = self._score_predictor()
        unit = c.frame_scale if c.frame == "sensor" else 1.0
        bounds = ([[c.child_offset / unit] * 2 + [c.child_reach_z / unit]] * (c.children - c.far_children)
                  + [[c.far_offset / unit] * 2 + [c.far_reach_z / unit]] * c.far_children)
        self.offsets = ChildOffsets(sum(c.score_edge_channels), c.score_embed, c.up_channels, c.children, bounds,
                                    scores=c.child_scores)

    def decode(self, x, centre, scale, extra) -> dict:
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
    def kept_points(self, points, intensity=None, out=None) -> list[torch.Tensor]:
        return self.surface_points(points, intensity=intensity, out=out)

    @torch.no_grad()
    def surface_points(self, points: torch.Tensor, threshold: float | None = None,
                       intensity: torch.Tensor | None = None, out: dict | None = None) -> list[torch.Tensor]:
        """Inference: for each cloud of ``points [B, N, 3]`` (m) the children of its distinct input points
        whose score is at least ``threshold`` (default ``config.keep_threshold``, and for the far children
        ``config.far_keep_threshold`` when set), ``[n_b, 3]`` m each (a cloud can keep none). Eval mode is
        the caller's business. ``out``: this model's forward output for these points when the caller has it
        already."""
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


NETWORKS: dict[str, type[MilliPCD]] = {"global": GlobalMilliPCD, "local": LocalMilliPCD}   # decoder -> network

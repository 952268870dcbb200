"""Confidence Score Predictor (paper Table 1): how likely each noisy input point lies on a real surface."""

from __future__ import annotations

import torch
from torch import nn

from millipcd.model.ops import EdgeConv, knn, make_norm, shared_mlp


class ScorePredictor(nn.Module):
    """Dense DGCNN: EdgeConv layers (k neighbours, max aggregation; the first graph in xyz, later ones
    rebuilt in feature space), concatenation of all layers, embedding + global max pool, then a per-point
    MLP head over [local, global] features with a sigmoid.

    ``forward(xyz float [B, N, 3]) -> score float [B, N]`` in (0, 1). Permutation equivariant.
    """

    def __init__(self, edge_channels=(64, 64, 128, 256), embed=512, head=(256, 128), k=16, norm="none",
                 dynamic_graph: bool = True, in_features: int = 0):
        super().__init__()
        # dynamic_graph=False keeps the first layer's xyz neighbours for every layer (a static graph): the
        # feature-space kNN of DGCNN is most of the cost at 2048 points, and local surface geometry is
        # what the xyz neighbourhood describes.
        self.dynamic_graph = dynamic_graph
        chans = [3 + in_features, *edge_channels]   # xyz, then per-point features (e.g. log intensity)
        self.edges = nn.ModuleList(EdgeConv(a, b, k, norm) for a, b in zip(chans[:-1], chans[1:]))
        local = sum(edge_channels)
        self.embed = shared_mlp([local, embed], norm)
        # First head layer on [local, global] split in two: the global half is the same for every point,
        # so it runs once per cloud (same function as one Linear on the concatenation, N times cheaper).
        self.head_local = nn.Linear(local, head[0])
        self.head_global = nn.Linear(embed, head[0], bias=False)
        self.head_act = nn.Sequential(make_norm(norm, head[0]), nn.LeakyReLU(0.2, inplace=True))
        self.head = shared_mlp([*head, 1], norm, last_act=False)

    def forward(self, xyz: torch.Tensor, extra: torch.Tensor | None = None) -> torch.Tensor:
        return self.head_score(*self.features(xyz, extra))

    def features(self, xyz: torch.Tensor, extra: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """``(local [B, N, sum(edge_channels)], glob [B, embed])``: the concatenated EdgeConv features of
        every point and their embedded global max (shared with the local decoder's offset head).
        ``extra [B, N, in_features]``: per-point features beside xyz (the graph is always built on xyz)."""
        feats, h, idx = [], xyz if extra is None else torch.cat([xyz, extra], dim=-1), None
        for i, edge in enumerate(self.edges):
            if i == 0 or not self.dynamic_graph:
                idx = knn(xyz, edge.k) if idx is None else idx
                h = edge(h, idx)
            else:
                h = edge(h, None)
            feats.append(h)
        local = torch.cat(feats, dim=-1)
        return local, self.embed.max_over_points(local)

    def head_score(self, local: torch.Tensor, glob: torch.Tensor) -> torch.Tensor:
        """``score [B, N]`` in (0, 1) from :meth:`features`."""
        out = self.head(self.head_act(self.head_local(local) + self.head_global(glob)[:, None, :]))
        return torch.sigmoid(out.squeeze(-1))

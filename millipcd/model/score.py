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

    def __init__(self, edge_channels=(64, 64, 128, 256), embed=512, head=(256, 128), k=16, norm="none"):
        super().__init__()
        chans = [3, *edge_channels]
        self.edges = nn.ModuleList(EdgeConv(a, b, k, norm) for a, b in zip(chans[:-1], chans[1:]))
        local = sum(edge_channels)
        self.embed = shared_mlp([local, embed], norm)
        # First head layer on [local, global] split in two: the global half is the same for every point,
        # so it runs once per cloud (same function as one Linear on the concatenation, N times cheaper).
        self.head_local = nn.Linear(local, head[0])
        self.head_global = nn.Linear(embed, head[0], bias=False)
        self.head_act = nn.Sequential(make_norm(norm, head[0]), nn.LeakyReLU(0.2, inplace=True))
        self.head = shared_mlp([*head, 1], norm, last_act=False)

    def forward(self, xyz: torch.Tensor) -> torch.Tensor:
        feats, h = [], xyz
        for i, edge in enumerate(self.edges):
            h = edge(h, knn(xyz, edge.k) if i == 0 else None)
            feats.append(h)
        local = torch.cat(feats, dim=-1)                                  # [B, N, sum(edge_channels)]
        glob = self.embed.max_over_points(local)[:, None, :]        # [B, 1, embed]
        out = self.head(self.head_act(self.head_local(local) + self.head_global(glob)))
        return torch.sigmoid(out.squeeze(-1))

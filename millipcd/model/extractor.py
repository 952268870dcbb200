"""Noise-Aware Feature Extractor (paper Table 2): PointNet++ set abstraction over [score, xyz]."""

from __future__ import annotations

import torch
from torch import nn

from millipcd.model.ops import (ball_query, farthest_point_sample, flat_rows, gather_max, index_points, make_norm,
                                shared_mlp)


class SetAbstraction(nn.Module):
    """One PointNet++ SA level: FPS picks ``npoint`` centres, ball query groups ``nsample`` neighbours
    within ``radius``, a shared MLP over [relative xyz / radius, features] is max-pooled per group.

    ``forward(xyz [B, N, 3], feats [B, N, C] or None) -> (centres [B, S, 3], feats [B, S, C_out])``.
    The MLP's first Linear is applied per point and gathered (W·[(x_j − c)/r, f_j] = W·[x_j/r, f_j] −
    W_xyz·c/r): the same function as on the grouped rows, ``nsample·S/N`` times fewer multiplications.
    """

    def __init__(self, npoint: int, radius: float, nsample: int, in_channels: int, channels, norm="none"):
        super().__init__()
        self.npoint, self.radius, self.nsample = npoint, radius, nsample
        self.first = nn.Linear(in_channels + 3, channels[0])
        self.first_act = nn.Sequential(make_norm(norm, channels[0]), nn.LeakyReLU(0.2, inplace=True))
        self.mlp = shared_mlp(list(channels), norm)
        self.rows_independent = norm != "batch"   # no BatchNorm: each grouped row's MLP output is its own

    def forward(self, xyz, feats):
        centres = index_points(xyz, farthest_point_sample(xyz, self.npoint))
        idx = ball_query(xyz, centres, self.radius, self.nsample)            # [B, S, nsample]
        scaled = xyz / self.radius
        per_point = self.first(scaled if feats is None else torch.cat([scaled, feats], dim=-1))
        # −W_xyz·c/r with the minus sign on the small [B, S, C1] term (bit-identical to subtracting it):
        # the backward of a broadcast subtraction negates the whole [B, S, nsample, C1] gradient first.
        centre_term = (centres / self.radius) @ -self.first.weight[:, :3].T   # [B, S, C1]
        if self.rows_independent:
            return centres, self._grouped_max_distinct(idx, per_point, centre_term)
        h = self.first_act(index_points(per_point, idx) + centre_term[:, :, None, :])
        return centres, self.mlp(h).max(dim=2).values

    def _grouped_max_distinct(self, idx, per_point, centre_term):
        """``max over the group of mlp(first_act(per_point[idx] + centre))``, the MLP run once per distinct
        (centre, neighbour) pair.

        Ball query fills the slots beyond the points inside the radius with copies of slot 0 (the
        nearest), whose rows are copies too: the max over the group is the same without them, so the
        MLP runs only on slot 0 and on the slots that differ from it (about 70 % of the slots on
        simulated patches, 10-40 % on Gaussian test clouds), and the max over each group reads its rows
        with :func:`gather_max` (copies point at slot 0's row, which also gets their gradient, as with
        ``max`` over the copies).
        """
        B, S, K = idx.shape
        N, C1 = per_point.shape[1:]
        distinct = idx != idx[..., :1]
        distinct[..., 0] = True
        flat = distinct.view(-1)
        slots = flat.nonzero().squeeze(1)                                   # [V] computed slots
        rows = flat_rows(idx, N).view(-1)[slots]
        h = per_point.reshape(B * N, C1).index_select(0, rows)
        h = self.first_act(h + centre_term.reshape(B * S, C1).index_select(0, slots // K))
        h = self.mlp(h)                                                     # [V, C_out]
        packed = (flat.cumsum(0) - 1).view(B * S, K)                        # row of h of each slot
        packed = torch.where(distinct.view(B * S, K), packed, packed[:, :1])
        return gather_max(h[None], packed[None])[0].view(B, S, -1)


class FeatureExtractor(nn.Module):
    """SA levels, then a global level (MLP over [xyz, feats] of all remaining centres, max pool).

    ``forward(xyz [B, N, 3], score [B, N] or None) -> code [B, code_dim]``; ``in_channels`` is 1 with the
    score channel and 0 without (the ablation). Permutation invariant.
    """

    def __init__(self, levels, global_channels=(256, 512), code_dim=512, in_channels=1, norm="none"):
        super().__init__()
        self.levels = nn.ModuleList()
        c = in_channels
        for npoint, radius, nsample, channels in levels:
            self.levels.append(SetAbstraction(npoint, radius, nsample, c, channels, norm))
            c = channels[-1]
        self.global_mlp = shared_mlp([c + 3, *global_channels, code_dim], norm)

    def forward(self, xyz: torch.Tensor, score: torch.Tensor | None = None) -> torch.Tensor:
        feats = None if score is None else score[..., None]
        for level in self.levels:
            xyz, feats = level(xyz, feats)
        h = xyz if feats is None else torch.cat([xyz, feats], dim=-1)
        return self.global_mlp.max_over_points(h)

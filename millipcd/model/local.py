"""The local surface decoder's blocks (the network: :class:`~millipcd.model.network.LocalMilliPCD`, its
config :class:`~millipcd.model_config.LocalConfig`; the ``surface`` and ``surface_far`` presets).

The paper's decoder grows the whole output from one global shape code; with a few hundred training patches
that code cannot say where a wall is, and the network learns to spread points through the volume around
the radar's path (Chamfer and EMD reward that spread when the input says little). This decoder works
locally instead, as point-upsampling networks do (PU-Net, PU-GCN): every coarse point gets

- a confidence score (the probability that it lies within ``surface_distance`` of a real surface), and
- ``children`` points at learned offsets (at most ``child_offset`` m from it horizontally and
  ``child_reach_z`` m vertically: walls run from floor to ceiling, while the ISK's two antenna rows see them
  as a few 7.5° layers) that spread over the surface around it and pull a point that sits off the surface
  onto it,

both from the same per-point EdgeConv features joined with a global code, and (``child_scores``) a confidence
of its own for every child, the probability that the child lies within ``surface_distance`` of a surface.
The output is the children of the confident points (and, with child scores, only the confident children:
a child sent far to find a floor that is not there is dropped instead of costing precision). Every coarse point
of every patch is one training example of "what does the surface around this echo look like", thousands per
patch instead of one global code.
"""

from __future__ import annotations

import torch
from torch import nn

from millipcd.model.ops import index_points, shared_mlp


class ChildOffsets(nn.Module):
    """Per-point head: ``local [B, N, C_l]`` and ``glob [B, C_g]`` features → ``offsets [B, N, r, 3]``,
    coordinate i within ``±bound[i]`` (tanh), in the network's normalised units, and with ``scores`` the
    children's confidences ``[B, N, r]`` in (0, 1) (None without): ``forward`` returns ``(offsets, scores)``.
    Permutation equivariant over N (the global part is the same for every point)."""

    def __init__(self, local_channels: int, global_channels: int, hidden: int, children: int, bound,
                 scores: bool = False):
        """``bound``: ``[3]`` for every child, or ``[children, 3]`` one per child."""
        super().__init__()
        self.children_per_point = children
        self.scores = scores
        self.register_buffer("bound", torch.as_tensor(bound, dtype=torch.float32).expand(children, 3).clone(),
                             persistent=False)
        self.local = nn.Linear(local_channels, hidden)
        self.glob = nn.Linear(global_channels, hidden, bias=False)
        self.act = nn.LeakyReLU(0.2)
        self.mlp = shared_mlp([hidden, hidden, (4 if scores else 3) * children], last_act=False)

    def forward(self, local: torch.Tensor, glob: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        B, N, _ = local.shape
        h = self.act(self.local(local) + self.glob(glob)[:, None, :])
        out = self.mlp(h).view(B, N, self.children_per_point, 4 if self.scores else 3)
        offsets = self.bound * torch.tanh(out[..., :3])
        return offsets, (torch.sigmoid(out[..., 3]) if self.scores else None)


def select_parents(score: torch.Tensor, k: int) -> torch.Tensor:
    """long ``[B, k]``: the k highest-scoring points of ``score [B, N]`` (no gradient through the choice;
    the score is trained by its own loss)."""
    with torch.no_grad():
        return score.topk(min(k, score.shape[1]), dim=1).indices


def children_of(children: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """``children [B, N, r, 3]`` of the points ``idx long [B, K]`` → ``[B, K·r, 3]``."""
    B, N, r, _ = children.shape
    return index_points(children.reshape(B, N, r * 3), idx).reshape(B, -1, 3)

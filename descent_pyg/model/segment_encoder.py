"""Airfield (segment) encoder: PointNet-like over each segment's points in its own frame."""

from __future__ import annotations

import torch
from torch import nn

from descent_pyg.model.layers import POS_SCALE_M, mlp, reset_module


class SegmentEncoder(nn.Module):
    """Shared point MLP, max-pool, pooled feature concatenated back to every point, second MLP, max-pool.

    Each point is described by its position and the unit direction to the next point (the last point
    repeats the previous direction), positions divided by ``POS_SCALE_M``. The second MLP's first layer
    acts on ``[h_point, h_pooled]``; it is computed as ``W_p h_point + W_g h_pooled`` (the same linear map
    on the concatenation), so the pooled half is applied once per segment instead of once per point.

    A segment's token depends only on its points in its own frame, and a batch repeats segments (the
    scenes of one airport share most of their context; straight segments of equal length look alike), so
    the encoder runs once per distinct point set and gathers the tokens back (exactly the same output and
    parameter gradients; skipped when ``points`` itself requires a gradient).

    Args:
        dim: Output width ``D``.

    Shapes:
        points ``[S, P, 2]`` (metres, segment frame) -> ``[S, D]``.
    """

    POINT_FEATURES = 4

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.first = mlp(self.POINT_FEATURES, [dim], dim, norm=True)
        self.second_point = nn.Linear(dim, dim)
        self.second_pooled = nn.Linear(dim, dim, bias=False)
        self.second = nn.Sequential(nn.LayerNorm(dim), nn.ReLU(inplace=True), nn.Linear(dim, dim))
        self.reset_parameters()

    def reset_parameters(self) -> None:
        reset_module(self)

    @classmethod
    def point_features(cls, points: torch.Tensor) -> torch.Tensor:
        """``[S, P, 2]`` -> ``[S, P, 4]`` (x, y scaled; unit direction to the next point)."""
        step = points[:, 1:] - points[:, :-1]  # [S, P-1, 2]
        step = torch.cat([step, step[:, -1:]], dim=1) if step.shape[1] else torch.zeros_like(points)
        direction = step / step.norm(dim=-1, keepdim=True).clamp_min(1e-6)
        return torch.cat([points / POS_SCALE_M, direction], dim=-1)

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        if points.shape[0] > 1 and not points.requires_grad:  # (unique has no derivative w.r.t. its input)
            distinct, inverse = torch.unique(points.flatten(1), dim=0, return_inverse=True)  # [U, P*2], [S]
            return self.encode(distinct.view(-1, *points.shape[1:]))[inverse]
        return self.encode(points)

    def encode(self, points: torch.Tensor) -> torch.Tensor:
        """The PointNet on every segment of ``points`` ``[S, P, 2]`` -> ``[S, D]`` (no de-duplication)."""
        s, p, _ = points.shape
        h = self.first(self.point_features(points).reshape(s * p, -1))  # [S*P, D]
        pooled = h.view(s, p, -1).max(dim=1).values  # [S, D]; max's backward is a cheap scatter (amax's is not)
        h = self.second_point(h).view(s, p, -1) + self.second_pooled(pooled).unsqueeze(1)  # [S, P, D]
        return self.second(h).max(dim=1).values

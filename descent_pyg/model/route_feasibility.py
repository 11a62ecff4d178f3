"""Whether the focal agent's braking fits a route's first turn: kinematic features per candidate route.

An aircraft slows down before it turns. A landing roll brakes towards the exit it takes (in the simulator the first
exit past where its braking brings it to the exit speed; ``sim/routes.py``), and a taxiing aircraft slows for a
junction where it turns and keeps its speed where it goes straight. The route token describes the route's shape and
the focal token the agent's speeds, but the comparison between the two (how hard would it have to brake for this
route's turn, and how hard is it braking) is a product of both that the decoder has to learn from few examples.
:func:`feasibility_features` computes it directly per route: the arc length to the route's first turn (its direction
more than ``TURN_DEG`` off its initial one), the braking that turn needs to be taken at ``TURN_SPEED_MPS``, the
braking the agent shows over its last ``ACCEL_WINDOW_S`` seconds, and where that braking would stop it relative to
the turn. :class:`RouteFeasibilityEncoder` embeds them; the route decoder adds the result to each route's token.

Everything is in the focal frame and from the focal agent's own history, so the features hold at every airport and
in every runway configuration.
"""

from __future__ import annotations

import math

import torch
from torch import nn
from torch_geometric.data import HeteroData

from descent_pyg.core.keys import AGENT
from descent_pyg.model.layers import mlp, reset_module
from descent_pyg.model.tokens import focal_index

TURN_DEG = 30.0  # a route turns where its direction is this far off its initial one
TURN_SPEED_MPS = 10.0  # speed at which a turn is taken (the simulator's exits: 10-20 m/s, taxiway turns slower)
ACCEL_WINDOW_S = 3  # history steps (1 Hz) over which the agent's acceleration is measured
HIST_SPEED = 3  # column of agent.hist holding the speed (m/s; data/heterograph.py)
ARC_SCALE_M = 100.0
BRAKE_CLIP_MPS2 = 5.0
FEASIBILITY_FEATURES = 7


def first_turn_arc(pts: torch.Tensor, spacing_m: float) -> torch.Tensor:
    """Arc length (m) at which each route's direction first differs from its initial direction by more than
    ``TURN_DEG``; the route's length where it never does.

    Shapes:
        pts ``[B, R, M, 2]`` -> ``[B, R]``.
    """
    m = pts.shape[2]
    step = pts[:, :, 1:] - pts[:, :, :-1]  # [B, R, M-1, 2]
    tangent = step / step.norm(dim=-1, keepdim=True).clamp_min(1e-6)
    start = pts[:, :, 2] - pts[:, :, 0]
    start = start / start.norm(dim=-1, keepdim=True).clamp_min(1e-6)  # [B, R, 2]
    cos = (tangent * start.unsqueeze(2)).sum(-1)  # [B, R, M-1]
    turned = cos < math.cos(math.radians(TURN_DEG))
    first = torch.where(turned.any(-1), turned.float().argmax(-1), torch.full_like(turned[..., 0], m - 1, dtype=torch.long))
    return first.to(pts.dtype) * spacing_m


def focal_speed_accel(data: HeteroData) -> torch.Tensor:
    """The focal agent's current speed and its mean acceleration over the last ``ACCEL_WINDOW_S`` steps (0 where
    those steps are missing).

    Shapes:
        -> ``[B, 2]`` (m/s, m/s²).
    """
    focal = focal_index(data)
    hist, mask = data[AGENT].hist[focal], data[AGENT].hist_mask[focal]  # [B, H, D], [B, H]
    speed = hist[:, :, HIST_SPEED]
    w = ACCEL_WINDOW_S
    ok = mask[:, -1] & mask[:, -1 - w]
    accel = torch.where(ok, (speed[:, -1] - speed[:, -1 - w]) / w, torch.zeros_like(speed[:, -1]))
    return torch.stack([speed[:, -1], accel], dim=-1)


def feasibility_features(pts: torch.Tensor, speed_accel: torch.Tensor, spacing_m: float) -> torch.Tensor:
    """Per route: log arc to the first turn, the braking that turn needs (m/s², clipped), the agent's braking, their
    difference, the log arc at which the agent's braking would stop it, that minus the log turn arc, and the time to
    the turn at the current speed (units of 10 s, clipped).

    Shapes:
        pts ``[B, R, M, 2]``, speed_accel ``[B, 2]`` -> ``[B, R, FEASIBILITY_FEATURES]``.
    """
    d_turn = first_turn_arc(pts, spacing_m)  # [B, R]
    v, a = speed_accel[:, :1], speed_accel[:, 1:]  # [B, 1]
    need = ((v.square() - TURN_SPEED_MPS ** 2).clamp_min(0.0) / (2.0 * d_turn.clamp_min(spacing_m))).clamp(max=BRAKE_CLIP_MPS2)
    brake = (-a).clamp(0.0, BRAKE_CLIP_MPS2).expand_as(need)
    stop = v.square() / (2.0 * brake.clamp_min(0.05))  # [B, R] m
    log_turn = (d_turn / ARC_SCALE_M).log1p()
    log_stop = (stop / ARC_SCALE_M).log1p().clamp(max=5.0)
    time_turn = (d_turn / v.clamp_min(1.0) / 10.0).clamp(max=10.0)
    return torch.stack([log_turn, need, brake, need - brake, log_stop, log_stop - log_turn, time_turn], dim=-1)


class RouteFeasibilityEncoder(nn.Module):
    """Candidate routes (focal frame) and the focal agent's history -> one token per route of its kinematic fit.

    Args:
        dim: Token width ``D``.
        spacing_m: Arc length between route points (m).

    Shapes:
        ``forward(pts [B, R, M, 2], data)`` -> ``[B, R, D]``.
    """

    def __init__(self, dim: int, spacing_m: float) -> None:
        super().__init__()
        self.spacing_m = spacing_m
        self.net = mlp(FEASIBILITY_FEATURES, [dim], dim)
        self.reset_parameters()

    def reset_parameters(self) -> None:
        reset_module(self)

    def forward(self, pts: torch.Tensor, data: HeteroData) -> torch.Tensor:
        with torch.no_grad():
            feats = feasibility_features(pts, focal_speed_accel(data), self.spacing_m)
        return self.net(feats)

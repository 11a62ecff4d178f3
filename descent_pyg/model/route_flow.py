"""Where on the airfield a candidate route runs: an embedding of its course in the airport's own frame.

Everything else the network sees is relative to the focal agent, so it can tell which branches exist but
not which of them traffic takes from here: departures taxi towards the runway in use and arrivals towards
the aprons, along an airport's usual flows, and that depends on *where* the junction is. On simulated KMDW a
table of how often each candidate route was taken from the same segment in training picks the route the
aircraft follows first in 0.74 of the turning test scenes where the segment was seen, against 0.45-0.55 for the
relative-only route decoder on the same scenes (docs/decisions.md, "Route flows").

:class:`RouteFlowEncoder` turns every candidate route into world coordinates (the focal pose undoes the
focal frame), describes a subsample of its points by Fourier features of the position (scaled by
``SCALE_M``), the travel direction and the fraction of the route already run, adds a learned embedding of
the airport, and max-pools a point MLP over the route (PointNet style: "the route passes through here,
heading this way"). The result is added to the route's token, so the confidence head can learn the
airport's traffic flows. It deliberately breaks the rigid-motion invariance of the predictions: a route
decoder with it predicts per airport frame (``model.route_flow: false``, the default since 2026-12-22,
is the invariant model). The flows it learns are those of the training hours' runway configurations: at simulated
KSFO, whose test hours use a runway no training hour uses, it more than doubled the take-offs' error (docs/decisions.md,
"Route flows"), so it is for training data that covers an airport's configurations.
"""

from __future__ import annotations

import math
from typing import Sequence

import torch
from torch import nn
from torch_geometric.data import HeteroData

from descent_pyg.core.airports import AIRPORTS, airport_indices
from descent_pyg.core.geometry_t import to_world_t
from descent_pyg.core.keys import AGENT
from descent_pyg.model.layers import mlp, reset_module
from descent_pyg.model.tokens import focal_index

SCALE_M = 4000.0  # position scale of the Fourier features: the airfields reach ~4 km from their reference point
NUM_FREQS = 7  # octaves: periods from 8 km down to 125 m (taxiways lie ~100-300 m apart)
STRIDE = 4  # every 4th route point (40 m apart at the default spacing) enters the pooling
POINT_FEATURES = 4 * NUM_FREQS + 3  # sin/cos per octave of x and y, cos/sin of the heading, run fraction


def airport_index(data: HeteroData, airports: Sequence[str] = AIRPORTS) -> torch.Tensor:
    """``[B]`` index in ``airports`` of each scene's airport (``data.airport``; see
    :func:`~descent_pyg.core.airports.airport_indices`, which raises on a missing or unknown one)."""
    return torch.tensor(airport_indices(getattr(data, "airport", None), airports), dtype=torch.long,
                        device=data[AGENT].pos.device)


def course_features(world: torch.Tensor) -> torch.Tensor:
    """Point features of routes given in world coordinates (m): Fourier features of the position, the unit
    travel direction and the fraction of the route run so far.

    Shapes:
        world ``[B, C, M, 2]`` -> ``[B, C, M, POINT_FEATURES]``.
    """
    m = world.shape[2]
    step = torch.cat([world[:, :, 1:] - world[:, :, :-1], world[:, :, -1:] - world[:, :, -2:-1]], dim=2)
    direction = step / step.norm(dim=-1, keepdim=True).clamp_min(1e-6)  # [B, C, M, 2]
    freqs = math.pi * 2.0 ** torch.arange(NUM_FREQS, device=world.device, dtype=world.dtype)  # [K]
    angle = (world / SCALE_M).unsqueeze(-1) * freqs  # [B, C, M, 2, K]
    fourier = torch.cat([angle.sin(), angle.cos()], dim=-1).flatten(-2)  # [B, C, M, 4K]
    run = torch.linspace(0.0, 1.0, m, device=world.device, dtype=world.dtype).view(1, 1, m, 1).expand(*world.shape[:3], 1)
    return torch.cat([fourier, direction, run], dim=-1)


class RouteFlowEncoder(nn.Module):
    """Candidate routes in the focal frame -> one token per route describing its course on the airfield.

    Args:
        dim: Token width ``D``.
        num_airports: Rows of the airport embedding (``len(AIRPORTS)``).

    Shapes:
        ``forward(pts [B, C, M, 2] focal frame, data)`` -> ``[B, C, D]`` (the focal pose and airport come from
        ``data``).
    """

    def __init__(self, dim: int, num_airports: int = len(AIRPORTS)) -> None:
        super().__init__()
        self.point = mlp(POINT_FEATURES, [dim], dim)
        self.airport = nn.Embedding(num_airports, dim)
        self.out = mlp(dim, [dim], dim)
        self.reset_parameters()

    def reset_parameters(self) -> None:
        reset_module(self)

    def forward(self, pts: torch.Tensor, data: HeteroData) -> torch.Tensor:
        focal = focal_index(data)  # [B]
        pos, yaw = data[AGENT].pos[focal], data[AGENT].yaw[focal]  # [B, 2], [B]
        b, c, m, _ = pts.shape
        world = to_world_t(pts.reshape(b, c * m, 2), pos, yaw).view(b, c, m, 2)
        feats = course_features(world)[:, :, ::STRIDE]  # [B, C, M', F]
        hidden = self.point(feats) + self.airport(airport_index(data)).view(b, 1, 1, -1)  # [B, C, M', D]
        return self.out(torch.relu(hidden).amax(dim=2))  # [B, C, D]

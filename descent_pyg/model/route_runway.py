"""What a candidate route runs into: the first runway in use ahead along it (``routes.runway_state``).

The route points carry the state now of the runway under them (``data['route'].runway_state``,
:mod:`descent_pyg.sampling.runway_state`: in use by another agent, occupied, the fastest user's speed). A route
token built from all its points at once would have to learn that state separately at every point index, and the
state is non-zero in about a tenth of the scenes; so the decoder reads a position-free summary instead: whether
the route runs onto a runway in use, how far ahead that is, and the state there. An aircraft at a hold line waits
while its runway is in use and goes when it is free, and the summary lets the confidence and speed heads tell the
two apart (an agent's probability of entering was the same either way without it, BENCHMARKS.md "Live alerts").
"""

from __future__ import annotations

import torch
from torch import nn

from descent_pyg.model.layers import mlp, reset_module

AHEAD_SCALE_M = 400.0  # distance scale of the "how far ahead" feature (a hold line lies ~75-90 m before its runway)
SUMMARY_FEATURES = 4  # runs onto a runway in use, distance to it / AHEAD_SCALE_M, occupied there, user's speed there


def runway_ahead(state: torch.Tensor, spacing_m: float) -> torch.Tensor:
    """Per route, the first point on a runway in use and its state.

    Args:
        state: ``[B, C, M, 3]`` route points' runway state (in use, occupied, fastest user's speed / 50 m/s).
        spacing_m: Arc length between route points (m).

    Returns:
        ``[B, C, SUMMARY_FEATURES]``: in use ahead (0 / 1), distance to its first point / ``AHEAD_SCALE_M`` (the
        route's length where there is none), occupied and speed channels there (zeros where there is none).
    """
    m = state.shape[2]
    used = state[..., 0] > 0  # [B, C, M]
    steps = torch.arange(m, device=state.device).expand_as(used)
    first = torch.where(used, steps, torch.full_like(steps, m)).amin(-1)  # [B, C]; m: none
    found = first < m
    at = state.gather(2, first.clamp(max=m - 1)[..., None, None].expand(*first.shape, 1, state.shape[-1])).squeeze(2)
    at = at * found[..., None].to(state.dtype)  # [B, C, 3]
    dist = first.to(state.dtype) * (spacing_m / AHEAD_SCALE_M)
    return torch.cat([found.to(state.dtype)[..., None], dist[..., None], at[..., 1:]], dim=-1)


class RunwayAheadEncoder(nn.Module):
    """Route runway state -> a token added to the route's token.

    Shapes:
        ``forward(state [B, C, M, 3])`` -> ``[B, C, D]``.
    """

    def __init__(self, dim: int, spacing_m: float) -> None:
        super().__init__()
        self.spacing_m = spacing_m
        self.net = mlp(SUMMARY_FEATURES, [dim], dim)
        self.reset_parameters()

    def reset_parameters(self) -> None:
        reset_module(self)

    def forward(self, state: torch.Tensor) -> torch.Tensor:
        return self.net(runway_ahead(state, self.spacing_m))

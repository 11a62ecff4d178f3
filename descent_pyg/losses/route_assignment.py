"""Winner assignment for route-anchored candidates: the candidate on the route the ground truth follows.

With candidates anchored on routes, the winner-takes-all target is chosen by the anchor, not by the
prediction (MTR assigns its positive mode by the nearest intention point the same way): the routes whose
mean distance to the ground truth is within ``tol_m`` of the nearest route's are the ones the agent
follows, and among those the candidate with the lowest displacement wins (so repeated slots of one route
can specialise on different speeds). Early in training, when every candidate still moves at a similar
speed, a winner chosen by displacement alone is often a wrong branch at the right distance; the anchor
rule teaches the confidence head the branch and the speed head the profile along it.
"""

from __future__ import annotations

from typing import Tuple

import torch

STEP_STRIDE = 5  # ground-truth steps used for the route distance (every 5th: 10 of 50)


def polyline_distance(route_pts: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
    """Each point's distance (m) to every piece of every polyline.

    Shapes:
        route_pts ``[B, C, M, 2]``, points ``[B, F, >=2]`` -> ``[B, C, F, M-1]``.
    """
    a, b = route_pts[:, :, :-1], route_pts[:, :, 1:]  # [B, C, M-1, 2]
    ab = b - a
    p = points[:, None, :, None, :2]  # [B, 1, F, 1, 2]
    ap = p - a[:, :, None]  # [B, C, F, M-1, 2]
    t = ((ap * ab[:, :, None]).sum(-1) / ab.square().sum(-1).clamp_min(1e-9)[:, :, None]).clamp(0.0, 1.0)
    return (ap - t.unsqueeze(-1) * ab[:, :, None]).norm(dim=-1)


def route_distance(route_pts: torch.Tensor, target: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean distance (m) of the valid ground-truth positions to each route's polyline.

    Shapes:
        route_pts ``[B, C, M, 2]``, target ``[B, F, >=2]``, mask ``[B, F]`` -> ``[B, C]``.
    """
    dist = polyline_distance(route_pts, target).amin(-1)  # [B, C, F]
    w = mask[:, None].to(dist.dtype)
    return (dist * w).sum(-1) / w.sum(-1).clamp_min(1.0)


def route_winner(route_pts: torch.Tensor, ade: torch.Tensor, target: torch.Tensor, mask: torch.Tensor,
                 tol_m: float) -> torch.Tensor:
    """Index of the winning candidate: lowest ``ade`` among the candidates on the ground truth's route.

    ``C = R * S`` candidates run along the ``R`` routes, ``S`` consecutive ones per route.

    Shapes:
        route_pts ``[B, R, M, 2]``, ade ``[B, C]``, target ``[B, F, >=2]``, mask ``[B, F]`` -> ``[B]`` long.
    """
    return route_assignment(route_pts, ade, target, mask, tol_m)[0]


def route_assignment(route_pts: torch.Tensor, ade: torch.Tensor, target: torch.Tensor, mask: torch.Tensor,
                     tol_m: float) -> Tuple[torch.Tensor, torch.Tensor]:
    """The winner (see :func:`route_winner`) and its *equivalents*: the candidates of the winner's speed slot on
    every route the ground truth follows (routes that coincide over the ground truth's extent and part only
    beyond it cannot be told apart by the data, so the confidence target is their slot, not one of them).

    Shapes:
        route_pts ``[B, R, M, 2]``, ade ``[B, C]``, target ``[B, F, >=2]``, mask ``[B, F]`` ->
        ``(winner [B] long, equivalent [B, C] bool)`` (the winner is always among its equivalents).
    """
    with torch.no_grad():
        per_route = ade.shape[1] // route_pts.shape[1]
        every = slice(STEP_STRIDE - 1, None, STEP_STRIDE)  # the route a track follows shows at 5 s intervals
        dist = route_distance(route_pts, target[:, every], mask[:, every]).repeat_interleave(per_route, dim=1)  # [B, C]
        on_route = dist <= dist.amin(-1, keepdim=True) + tol_m
        winner = torch.where(on_route, ade, torch.full_like(ade, float("inf"))).argmin(-1)
        slot = torch.arange(ade.shape[1], device=ade.device) % per_route  # [C]
        equivalent = on_route & (slot[None] == (winner % per_route)[:, None])
        equivalent[torch.arange(ade.shape[0], device=ade.device), winner] = True
        return winner, equivalent

"""Training target of the route decoder's goal distribution (:mod:`descent_pyg.model.route_goals`): on each route
the ground truth follows, the goal point nearest to its end point (DenseTNT's target: the closest candidate)."""

from __future__ import annotations

from typing import Optional

import torch

KERNEL_FRACTION = 0.1  # the kernel's width grows with the end point's distance: max(kernel_m, 10 % of it)


def nearest_goal(goal_xy: torch.Tensor, end_xy: torch.Tensor) -> torch.Tensor:
    """On every route, the index of the goal point nearest to ``end_xy``.

    Shapes:
        goal_xy ``[B, R, A, 2]``, end_xy ``[B, 2]`` -> ``[B, R]`` long.
    """
    return (goal_xy - end_xy[:, None, None, :]).norm(dim=-1).argmin(-1)


def goal_target_loss(goal_logits: torch.Tensor, goal_xy: torch.Tensor, on_route: torch.Tensor,
                     end_xy: torch.Tensor, kernel_m: Optional[float] = None) -> torch.Tensor:
    """Cross-entropy of the joint goal distribution toward the ground truth's end point: ``-log`` of the summed
    probability of the nearest goal on every route it follows (those routes coincide over the ground truth, so
    the data cannot tell them apart; the same rule as the candidates' confidence target).

    With ``kernel_m``, ``-log sum_g w_g p_g`` instead, over every goal of every route: ``w_g`` is 1 at those nearest
    goals and a Gaussian of the goal's distance to the end point elsewhere, of width
    ``max(kernel_m, KERNEL_FRACTION * |end|)`` (a goal near the end point is worth mass whichever route it is on;
    the width follows the lateral hit's tolerance, which grows with the offset).

    Shapes:
        goal_logits ``[B, R, A]``, goal_xy ``[B, R, A, 2]``, on_route ``[B, R]`` bool, end_xy ``[B, 2]`` (the ground
        truth at the last future step) -> ``[B]``.
    """
    with torch.no_grad():
        target = nearest_goal(goal_xy, end_xy)  # [B, R]
    total = goal_logits.flatten(1).logsumexp(-1)
    if kernel_m is None:
        at = goal_logits.gather(-1, target.unsqueeze(-1)).squeeze(-1)  # [B, R]
        return total - at.masked_fill(~on_route, float("-inf")).logsumexp(-1)
    with torch.no_grad():
        width = (KERNEL_FRACTION * end_xy.norm(dim=-1)).clamp_min(kernel_m)  # [B]
        dist = (goal_xy - end_xy[:, None, None, :]).norm(dim=-1)  # [B, R, A]
        log_w = -0.5 * (dist / width[:, None, None]).square()
        nearest = torch.zeros_like(log_w, dtype=torch.bool).scatter_(-1, target.unsqueeze(-1), True) & on_route[..., None]
        log_w = log_w.masked_fill(nearest, 0.0)
    return total - (goal_logits + log_w).flatten(1).logsumexp(-1)

"""Training target of the route decoder's goal distribution (:mod:`descent_pyg.model.route_goals`): on each route
the ground truth follows, the goal point nearest to its end point (DenseTNT's target: the closest candidate)."""

from __future__ import annotations

import torch


def nearest_goal(goal_xy: torch.Tensor, end_xy: torch.Tensor) -> torch.Tensor:
    """On every route, the index of the goal point nearest to ``end_xy``.

    Shapes:
        goal_xy ``[B, R, A, 2]``, end_xy ``[B, 2]`` -> ``[B, R]`` long.
    """
    return (goal_xy - end_xy[:, None, None, :]).norm(dim=-1).argmin(-1)


def goal_target_loss(goal_logits: torch.Tensor, goal_xy: torch.Tensor, on_route: torch.Tensor,
                     end_xy: torch.Tensor) -> torch.Tensor:
    """Cross-entropy of the joint goal distribution toward the ground truth's end point: ``-log`` of the summed
    probability of the nearest goal on every route it follows (those routes coincide over the ground truth, so
    the data cannot tell them apart; the same rule as the candidates' confidence target).

    Shapes:
        goal_logits ``[B, R, A]``, goal_xy ``[B, R, A, 2]``, on_route ``[B, R]`` bool, end_xy ``[B, 2]`` (the ground
        truth at the last future step) -> ``[B]``.
    """
    with torch.no_grad():
        target = nearest_goal(goal_xy, end_xy)  # [B, R]
    at = goal_logits.gather(-1, target.unsqueeze(-1)).squeeze(-1)  # [B, R]
    return goal_logits.flatten(1).logsumexp(-1) - at.masked_fill(~on_route, float("-inf")).logsumexp(-1)

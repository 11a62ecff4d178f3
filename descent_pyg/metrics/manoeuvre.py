"""Manoeuvre classes of a focal agent's ground truth, and the lateral hit of the predicted modes.

Everything is in the focal frame at the last history step: x along the heading, y to the side (m).
The classes are disjoint and tried in this order:

- ``turning``: the ground truth's position at its last valid future step lies more than
  ``TURN_LATERAL_M`` (50 m) to the side of the heading line, ``|y| > 50 m``.
- ``starting``: not turning, speed at the last history step below ``STILL_SPEED_MPS`` (1 m/s), and the
  ground truth moves at least ``START_MOVE_M`` (10 m) by its last valid step.
- ``stationary``: speed below 1 m/s and the ground truth moves less than 10 m.
- ``straight``: everything else (moving at the last history step and ending within 50 m of the heading line).

A sample without any valid future step is classified from its (padded) first step; its metrics are NaN.
"""

from __future__ import annotations

from typing import List

import torch

from descent_pyg.core.geometry_t import lateral_tolerance
from descent_pyg.metrics.displacement import last_valid_step

MANOEUVRES = ("turning", "starting", "stationary", "straight")
TURN_LATERAL_M = 50.0
STILL_SPEED_MPS = 1.0
START_MOVE_M = 10.0


def _last_xy(gt: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Ground-truth position at the last valid step. ``[B, F, D], [B, F] -> [B, 2]``."""
    idx = last_valid_step(mask)[:, None, None].expand(-1, 1, 2)
    return gt[..., :2].gather(1, idx).squeeze(1)


def classify_manoeuvre(gt: torch.Tensor, mask: torch.Tensor, speed: torch.Tensor) -> torch.Tensor:
    """Manoeuvre class of every sample, as an index into :data:`MANOEUVRES`.

    Args:
        gt: Ground-truth future in the focal frame (x, y in m).
        mask: Valid future steps.
        speed: Speed at the last history step (m/s; column 3 of ``agent.hist``).

    Returns:
        Class indices, long.

    Shapes:
        gt ``[B, F, D]`` (D >= 2), mask ``[B, F]``, speed ``[B]`` -> ``[B]``.
    """
    end = _last_xy(gt, mask)  # [B, 2]
    turning = end[:, 1].abs() > TURN_LATERAL_M
    still = speed < STILL_SPEED_MPS
    moves = end.norm(dim=-1) >= START_MOVE_M
    cls = torch.full_like(speed, MANOEUVRES.index("straight"), dtype=torch.long)
    cls[still & ~moves] = MANOEUVRES.index("stationary")
    cls[still & moves] = MANOEUVRES.index("starting")
    cls[turning] = MANOEUVRES.index("turning")
    return cls


def manoeuvre_names(cls: torch.Tensor) -> List[str]:
    """Class names of :func:`classify_manoeuvre`'s indices. ``[B] -> B`` strings."""
    return [MANOEUVRES[int(c)] for c in cls]


def lateral_hit(pred: torch.Tensor, gt: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """1.0 where some mode ends laterally within ``max(25 m, 30 % of |y_gt|)`` of the ground truth.

    Both are taken at the ground truth's last valid step; y is the focal frame's lateral axis.

    Shapes:
        pred ``[B, K, F, D]``, gt ``[B, F, D]``, mask ``[B, F]`` -> ``[B]`` (NaN without a valid step).
    """
    idx = last_valid_step(mask)[:, None, None].expand(-1, pred.shape[1], 1)
    pred_y = pred[..., 1].gather(-1, idx).squeeze(-1)  # [B, K]
    gt_y = _last_xy(gt, mask)[:, 1]  # [B]
    tol = lateral_tolerance(gt_y)  # [B]
    hit = ((pred_y - gt_y[:, None]).abs() <= tol[:, None]).any(-1).to(pred.dtype)
    return torch.where(mask.any(-1), hit, torch.full_like(hit, float("nan")))

"""Airport operation of a focal agent over its horizon: take-off, landing, standing or taxiing.

The manoeuvre classes (:mod:`descent_pyg.metrics.manoeuvre`) say what shape a ground truth has; the operation
says what the aircraft is doing, from its speeds alone (m/s, 1 Hz ground truth in the focal frame):

- ``landing``: faster than ``RUNWAY_SPEED_MPS`` (20 m/s, above any taxi speed) at the last history step and
  slower at the last valid future step than there: final approach, touchdown and the braking roll to an exit.
- ``take-off``: faster than 20 m/s and not slowing down (a take-off roll or climb-out under way), or slower
  than that and reaching ``LIFTOFF_SPEED_MPS`` (30 m/s) within the horizon (from a hold line, line-up or taxiing).
- ``standing``: slower than ``STILL_SPEED_MPS`` (1 m/s) at the last history step and not taking off (it may
  set off within the horizon).
- ``taxiing``: everything else.

A landing roll's exit and a take-off's line-up are where the turning scenes are hardest (RESULTS.md, by operation),
so the evaluation reports the turning scenes by operation too. The future speeds are the distances between
consecutive valid steps, the first one from the agent's current position (the focal frame's origin).
"""

from __future__ import annotations

from typing import List, Tuple

import torch

from descent_pyg.metrics.displacement import last_valid_step
from descent_pyg.metrics.manoeuvre import STILL_SPEED_MPS

OPERATIONS = ("take-off", "landing", "standing", "taxiing")
RUNWAY_SPEED_MPS = 20.0
LIFTOFF_SPEED_MPS = 30.0


def future_speeds(gt: torch.Tensor, mask: torch.Tensor) -> Tuple[torch.Tensor, torch.Tensor]:
    """Speeds (m per step) between consecutive future positions, the first from the origin, and whether both
    ends of each step are valid.

    Shapes:
        gt ``[B, F, D]`` (D >= 2), mask ``[B, F]`` -> ``(speed [B, F], valid [B, F] bool)``.
    """
    xy = gt[..., :2]
    prev = torch.cat([torch.zeros_like(xy[:, :1]), xy[:, :-1]], dim=1)
    prev_ok = torch.cat([torch.ones_like(mask[:, :1]), mask[:, :-1]], dim=1)
    return (xy - prev).norm(dim=-1), mask & prev_ok


def classify_operation(gt: torch.Tensor, mask: torch.Tensor, speed: torch.Tensor) -> torch.Tensor:
    """Operation of every sample, as an index into :data:`OPERATIONS` (rules in the module docstring).

    Args:
        gt: Ground-truth future in the focal frame (x, y in m), 1 s steps.
        mask: Valid future steps.
        speed: Speed at the last history step (m/s; column 3 of ``agent.hist``).

    Shapes:
        gt ``[B, F, D]``, mask ``[B, F]``, speed ``[B]`` -> ``[B]`` long.
    """
    step, valid = future_speeds(gt, mask)
    top = torch.where(valid, step, torch.zeros_like(step)).amax(dim=-1)  # [B]
    last = step.gather(1, last_valid_step(valid)[:, None]).squeeze(1)  # [B]: speed over the last valid step
    end = torch.where(valid.any(dim=-1), last, speed)
    fast = speed > RUNWAY_SPEED_MPS
    op = torch.full_like(speed, OPERATIONS.index("taxiing"), dtype=torch.long)
    op[speed < STILL_SPEED_MPS] = OPERATIONS.index("standing")
    op[~fast & (top > LIFTOFF_SPEED_MPS)] = OPERATIONS.index("take-off")
    op[fast & (end >= speed)] = OPERATIONS.index("take-off")
    op[fast & (end < speed)] = OPERATIONS.index("landing")
    return op


def operation_names(op: torch.Tensor) -> List[str]:
    """Operation indices -> names. ``[B] -> B`` strings."""
    return [OPERATIONS[int(i)] for i in op]

"""Goals along candidate routes: where on which route the agent will be at the end of the horizon.

The route decoder's speed slots give each route a few fixed progress hypotheses, and a confidence over
them. How far an aircraft gets in 50 s is itself multimodal (it waits at a hold line or goes, starts
now or in 20 s), and the slots' confidences did not tell those cases apart (docs/decisions.md). The
goal head scores instead a dense set of end points: every route sampled at ``A`` arc lengths, a joint
``R x A`` distribution trained by cross-entropy toward the goal nearest the ground truth's end point, in the manner of
TNT / DenseTNT's target candidates (here on the directed graph's routes rather than on lanes or a
grid). The ``k`` goals are chosen by coverage of that distribution, and each mode follows its route to
its goal with the speed profile of the candidate on that route whose own end lies nearest the goal,
rescaled in arc length to end there.

Arc bins (:func:`goal_arcs`) are 10 m wide up to 125 m and then grow by 8 % each: the lateral-hit
tolerance is 30 % of the offset, so a relative resolution of a few per cent suffices at long range.
The training target is in :mod:`descent_pyg.losses.goal_target`.

By default a route's bins are scored from the route's token alone. With ``model.goal_point_features`` each goal
also gets a term from its own features (:func:`goal_features`), as TNT scores each target candidate; off by
default (docs/decisions.md, "Tried and not adopted").
"""

from __future__ import annotations

from typing import Tuple

import torch
import torch.nn.functional as F

from descent_pyg.core.keys import ROUTE_POINT_KINDS, RUNWAY

GOAL_FINE_M = 10.0  # bin width near the agent (m)
GOAL_GROWTH = 0.08  # beyond FINE_M / GROWTH, bins grow geometrically by this factor
GOAL_ARC_SCALE_M = 100.0  # metres per unit of the goal features' arc lengths and positions
GOAL_POINT_FEATURES = ROUTE_POINT_KINDS + 6  # per goal (goal_features)
MIN_SHAPE_ARC_M = 1.0  # a candidate that moves less than this has no usable shape: a constant-acceleration ramp


def goal_arcs(max_arc_m: float, fine_m: float = GOAL_FINE_M, growth: float = GOAL_GROWTH) -> torch.Tensor:
    """Bin centres (m) from 0 to ``max_arc_m``: ``fine_m`` apart up to ``fine_m / growth``, then each
    ``1 + growth`` times the previous one; ``max_arc_m`` itself is the last centre.

    Shapes:
        -> ``[A]`` float.
    """
    if max_arc_m <= 0:
        raise ValueError(f"max_arc_m must be positive, got {max_arc_m}")
    switch = fine_m / growth
    centres = [0.0]
    while centres[-1] < max_arc_m:
        last = centres[-1]
        centres.append(last + fine_m if last < switch else last * (1.0 + growth))
    centres[-1] = float(max_arc_m)
    return torch.tensor(centres)


def goal_features(pts: torch.Tensor, kind: torch.Tensor, centres: torch.Tensor, goal_xy: torch.Tensor,
                  spacing_m: float) -> torch.Tensor:
    """What each goal point is, for scoring it on its own (TNT scores each target candidate from its features):
    the kind of the route there, the route's travel direction there and the point itself (agent frame), its
    arc length (log scale) and the share of the route so far that ran on the runway.

    How far a goal lies past the end of each of the route's speed candidates was a feature too, and
    made the starting and straight scenes worse (docs/decisions.md); it is left out.

    Shapes:
        pts ``[B, R, M, 2]``, kind ``[B, R, M]`` long, centres ``[A]``, goal_xy ``[B, R, A, 2]``
        -> ``[B, R, A, GOAL_POINT_FEATURES]``.
    """
    b, r, m, _ = pts.shape
    a = int(centres.numel())
    i = (centres / spacing_m).round().long().clamp(0, m - 2)  # [A] nearest route point of each goal
    step = pts[:, :, 1:] - pts[:, :, :-1]  # [B, R, M-1, 2]
    tangent = step[:, :, i] / step[:, :, i].norm(dim=-1, keepdim=True).clamp_min(1e-6)  # [B, R, A, 2]
    on_kind = F.one_hot(kind[:, :, i].clamp(0, ROUTE_POINT_KINDS - 1), ROUTE_POINT_KINDS).to(pts.dtype)  # [B, R, A, K]
    runway = (kind == RUNWAY).to(pts.dtype).cumsum(-1)[:, :, i] / (i + 1).to(pts.dtype)  # [B, R, A]
    arc = centres.view(1, 1, a).expand(b, r, a)
    log_arc = (arc / GOAL_ARC_SCALE_M).log1p().unsqueeze(-1)
    return torch.cat([on_kind, tangent, goal_xy / GOAL_ARC_SCALE_M, log_arc, runway.unsqueeze(-1)], dim=-1)


def prune_goals(goal_xy: torch.Tensor, goal_logits: torch.Tensor, keep: int) -> Tuple[torch.Tensor, ...]:
    """The ``keep`` most probable goals, for the selection (the rest holds little mass and costs ``G^2``).

    Shapes:
        goal_xy ``[B, G, 2]``, goal_logits ``[B, G]`` -> ``(xy [B, G', 2], logits [B, G'], index [B, G'] into G)``.
    """
    keep = min(keep, goal_logits.shape[1])
    index = goal_logits.topk(keep, dim=-1).indices  # [B, G']
    xy = goal_xy.gather(1, index.unsqueeze(-1).expand(-1, -1, 2))
    return xy, goal_logits.gather(1, index), index


def nearest_slot(slot_end: torch.Tensor, goal_arc: torch.Tensor) -> torch.Tensor:
    """The speed slot whose candidate ends nearest the goal, in log arc length (ratios, not metres, so a slot
    at 20 m is nearer a goal at 30 m than one at 5 m).

    Shapes:
        slot_end ``[B, k, S]`` (arc at the last step), goal_arc ``[B, k]`` -> ``[B, k]`` long.
    """
    gap = (slot_end.clamp_min(0.0) + MIN_SHAPE_ARC_M).log() - (goal_arc.unsqueeze(-1) + MIN_SHAPE_ARC_M).log()
    return gap.abs().argmin(-1)


def rescaled_arcs(arc: torch.Tensor, goal_arc: torch.Tensor) -> torch.Tensor:
    """A candidate's arc-length profile stretched to end at ``goal_arc``: ``goal * arc(t) / arc(F)``; where the
    candidate barely moves (``arc(F) < MIN_SHAPE_ARC_M``), a constant acceleration from standstill,
    ``goal * (t / F)^2``. Shapes stay monotone where the candidate's are; a goal of 0 holds still.

    Shapes:
        arc ``[B, k, F]``, goal_arc ``[B, k]`` -> ``[B, k, F]``.
    """
    f = arc.shape[-1]
    end = arc[..., -1:]
    ramp = (torch.arange(1, f + 1, device=arc.device, dtype=arc.dtype) / f).square()  # [F]
    moving = end > MIN_SHAPE_ARC_M
    shape = torch.where(moving, arc.clamp_min(0.0) / end.clamp_min(MIN_SHAPE_ARC_M), ramp.expand_as(arc))
    return goal_arc.unsqueeze(-1) * shape

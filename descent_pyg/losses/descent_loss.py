"""The DESCENT training/validation objective (one function serves both)."""

from __future__ import annotations

import math
from typing import Dict, Optional

import torch
import torch.nn.functional as F

from descent_pyg.core.config import LossConfig
from descent_pyg.core.errors import DescentInputError
from descent_pyg.losses.goal_target import goal_target_loss
from descent_pyg.losses.route_assignment import route_assignment
from descent_pyg.losses.sdf import SdfSource, as_lookup, sdf_penalty

_LOG_2PI = math.log(2 * math.pi)


def _sample_mean(values: torch.Tensor, weight: torch.Tensor, count: torch.Tensor) -> torch.Tensor:
    """``sum(values * weight) / max(count, 1)``; zero (and graph-connected) when nothing counts."""
    return (values * weight).sum() / count.clamp_min(1.0)


def best_mode(loc: torch.Tensor, target: torch.Tensor, mask: torch.Tensor) -> tuple:
    """Winner-takes-all selection by mean 2D displacement over valid steps (no gradient).

    Shapes:
        loc ``[B, k, F, 3]``, target ``[B, F, 3]``, mask ``[B, F]`` -> ``(best [B] long, ade [B, k] m)``.
    """
    with torch.no_grad():
        disp = (loc[..., :2] - target[:, None, :, :2]).norm(dim=-1)  # [B, k, F]
        steps = mask.sum(-1, keepdim=True).clamp_min(1)
        ade = (disp * mask[:, None]).sum(-1) / steps  # [B, k]
        return ade.argmin(-1), ade


def mode_outputs(out: Dict[str, torch.Tensor]) -> tuple:
    """``(loc, var, logits)`` the loss runs over: the candidates where the model has them, else the modes."""
    if "cand_loc" in out:
        return out["cand_loc"], out["cand_var"], out["cand_logits"]
    return out["loc"], out["var"], out["logits"]


def compute_losses(
    out: Dict[str, torch.Tensor],
    target: torch.Tensor,
    mask: torch.Tensor,
    cfg: LossConfig,
    sdf: Optional[SdfSource] = None,
    focal_pos: Optional[torch.Tensor] = None,
    focal_yaw: Optional[torch.Tensor] = None,
    airport_idx: Optional[torch.Tensor] = None,
) -> Dict[str, torch.Tensor]:
    """Winner-takes-all Gaussian NLL + confidence cross-entropy + SDF map compliance + best-mode regression.

    - best mode: the lowest mean x, y displacement over the valid steps (winner-takes-all); for route-anchored
      candidates (``route_pts`` in ``out``) the lowest among those on the ground truth's route
      (:func:`~descent_pyg.losses.route_assignment.route_winner`, ``cfg.route_assign_tol_m``; ``None``: by
      displacement alone);
    - ``nll``: Gaussian NLL (x, y, z; std clamped at ``cfg.min_std`` m / ``cfg.min_std_z``) of the best mode,
      summed over dims, averaged over valid steps;
    - ``reg``: smooth-L1 of the best mode's x, y error divided by ``cfg.reg_scale_m``, summed over x, y,
      averaged over valid steps (a variance-free gradient for the means; ``cfg.reg_weight = 0`` disables it);
    - ``cls``: cross-entropy of ``logits`` toward the best mode; for route candidates with
      ``cfg.cls_target == "equivalents"``, ``-log`` of the summed probability of the winner's equivalents
      (its speed slot on every route the ground truth follows,
      :func:`~descent_pyg.losses.route_assignment.route_assignment`);
    - ``sdf``: predictions (all modes, or the best only with ``cfg.sdf_best_mode_only``) moved to the world
      frame with ``focal_pos``/``focal_yaw`` (default: taken from ``out``), looked up in the airport's
      distance raster, ``relu(d - cfg.sdf_free_m)`` averaged over all ``F`` steps and the modes (metres).
      Samples without a raster contribute 0.
    - ``goal`` (route decoder with goals, ``goal_logits`` in ``out``): cross-entropy of the joint route x arc-bin
      distribution toward the goal points nearest the ground truth's last step on the routes it follows
      (:func:`~descent_pyg.losses.goal_target.goal_target_loss`), over the samples valid at the last step.
    Every term is averaged over the samples with at least one valid step (others contribute 0).
    Where the model returns candidates (``cand_loc``, ``cand_var``, ``cand_logits``: the route decoder), the
    winner, the cross-entropy and the SDF term run over all candidates, not only the ``k`` selected modes.

    Args:
        out: model output with ``loc [B, k, F, 3]``, ``var [B, k, F, 3]``, ``logits [B, k]``.
        target: ``[B, F, 3]`` ground truth in the focal frame (invalid steps may hold anything, even NaN).
        mask: ``[B, F]`` bool, True at valid steps.
        cfg: weights and floors.
        sdf: raster source (a lookup callable, a :class:`~descent_pyg.losses.sdf.RasterSet` or a sequence of
            ``(grid, origin, resolution)`` per airport index); ``None`` disables the term.
        focal_pos: ``[B, 2]`` focal positions (m, world frame).
        focal_yaw: ``[B]`` focal yaws (rad).
        airport_idx: ``[B]`` long index into the rasters (default: all 0).

    Returns:
        ``total`` (differentiable) and detached ``nll``, ``cls``, ``reg``, ``sdf``, ``goal``, ``min_ade`` (best-mode mean
        2D displacement, m) and ``num_valid`` (samples that counted).
    """
    loc, var, logits = mode_outputs(out)
    b = loc.shape[0]
    mask = mask.bool()
    target = torch.where(mask[..., None], target, torch.zeros_like(target))
    valid = mask.to(loc.dtype)  # [B, F]
    steps = valid.sum(-1)  # [B]
    counted = (steps > 0).to(loc.dtype)  # [B]
    num_valid = counted.sum()
    best, ade = best_mode(loc, target, mask)
    positive = None  # [B, C] bool: the candidates the confidence target spreads over (None: the winner alone)
    on_route = None  # [B, R] bool: the routes the ground truth follows
    if "route_pts" in out and cfg.route_assign_tol_m is not None:
        best, equivalent = route_assignment(out["route_pts"], ade, target, mask, cfg.route_assign_tol_m)
        on_route = equivalent.view(b, out["route_pts"].shape[1], -1).any(-1)
        if cfg.cls_target == "equivalents":
            positive = equivalent
        elif cfg.cls_target != "winner":
            raise DescentInputError(f"must be 'winner' or 'equivalents', got {cfg.cls_target!r}", field="loss.cls_target")
    rows = torch.arange(b, device=loc.device)

    floor = loc.new_tensor([cfg.min_std, cfg.min_std, cfg.min_std_z]).square()
    loc_b, var_b = loc[rows, best], var[rows, best].clamp_min(floor)  # [B, F, 3] each
    nll_steps = 0.5 * (_LOG_2PI + var_b.log() + (target - loc_b).square() / var_b).sum(-1)  # [B, F]
    nll_steps = torch.where(mask, nll_steps, torch.zeros_like(nll_steps))
    nll = _sample_mean(nll_steps.sum(-1) / steps.clamp_min(1.0), counted, num_valid)
    err = (loc_b[..., :2] - target[..., :2]) / cfg.reg_scale_m  # [B, F, 2]
    reg_steps = F.smooth_l1_loss(err, torch.zeros_like(err), reduction="none").sum(-1) * valid  # [B, F]
    reg = _sample_mean(reg_steps.sum(-1) / steps.clamp_min(1.0), counted, num_valid)
    if positive is None:
        cls_per = F.cross_entropy(logits, best, reduction="none")
    else:
        cls_per = logits.logsumexp(-1) - logits.masked_fill(~positive, float("-inf")).logsumexp(-1)
    cls = _sample_mean(cls_per, counted, num_valid)
    min_ade = _sample_mean(ade.amin(-1), counted, num_valid)

    sdf_term = loc.new_zeros(())
    if sdf is not None and cfg.sdf_weight != 0.0:
        focal_pos = out["focal_pos"] if focal_pos is None else focal_pos
        focal_yaw = out["focal_yaw"] if focal_yaw is None else focal_yaw
        if airport_idx is None:
            airport_idx = torch.zeros(b, dtype=torch.long, device=loc.device)
        penalty, has = sdf_penalty(loc[..., :2], focal_pos, focal_yaw, as_lookup(sdf), airport_idx, cfg.sdf_free_m)
        per_sample = penalty[rows, best] if cfg.sdf_best_mode_only else penalty.mean(-1)  # [B]
        sdf_term = _sample_mean(per_sample, counted * has.to(loc.dtype), num_valid)

    goal = loc.new_zeros(())
    if "goal_logits" in out and on_route is not None and cfg.goal_weight != 0.0:
        goal_per = goal_target_loss(out["goal_logits"], out["goal_xy"], on_route, target[:, -1, :2])
        ends = counted * valid[:, -1]  # only ground truths that reach the horizon's end have a goal there
        goal = _sample_mean(goal_per, ends, ends.sum())

    total = (cfg.nll_weight * nll + cfg.cls_weight * cls + cfg.reg_weight * reg + cfg.sdf_weight * sdf_term
             + cfg.goal_weight * goal)
    return {
        "total": total,
        "nll": nll.detach(),
        "cls": cls.detach(),
        "reg": reg.detach(),
        "sdf": sdf_term.detach(),
        "goal": goal.detach(),
        "min_ade": min_ade.detach(),
        "num_valid": num_valid.detach(),
    }

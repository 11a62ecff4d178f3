"""How well the mode probabilities rank and are calibrated, per sample (the alerts threshold on them).

The *best* modes are those whose error at the last mask-True step is within ``TIE_M`` of the lowest (the mode
minFDE scores, and any that coincide with it: a standing aircraft's modes that all stay put are equally right).
Per sample:
    - ``best_mode_prob``: the probability given to the best modes together (1 / k for uniform distinct modes);
    - ``top1_is_best``: 1.0 where the most probable mode is a best one (top-1 accuracy of the confidences);
    - ``top1_prob``: the most probable mode's probability;
    - ``best_mode_nll``: ``-log`` of ``best_mode_prob`` (floored at ``PROB_FLOOR``), the proper score that the
      calibration of ``training/calibration.py`` minimises (nats; log 4 = 1.386 for uniform distinct modes).
Averaged, ``top1_prob - top1_is_best`` is the confidence gap of the most probable mode (positive: over-confident),
a one-bin expected calibration error in the sense of Guo et al. (2017). Argoverse 2's brier-minFDE adds
``(1 - best_mode_prob)^2`` to minFDE in metres; on airfields, where minFDE is around 100 m, that term would vanish, so
the three figures are reported on their own.
"""

from __future__ import annotations

from typing import Dict

import torch

from descent_pyg.metrics.displacement import final_errors

MEASURES = ("best_mode_prob", "top1_is_best", "top1_prob", "best_mode_nll")
TIE_M = 1.0  # modes ending within this of the best one count as best too
PROB_FLOOR = 1e-6  # keeps the NLL of a best mode given (numerically) zero probability finite


def best_modes(pred: torch.Tensor, gt: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Which modes are best (within ``TIE_M`` of the lowest error at the last mask-True step).

    Shapes:
        pred ``[B, K, T, D]``, gt ``[B, T, D]``, mask ``[B, T]`` -> ``[B, K]`` bool.
    """
    fde = final_errors(pred, gt, mask)  # [B, K]
    return fde <= fde.amin(-1, keepdim=True) + TIE_M


def confidence_measures(pred: torch.Tensor, probs: torch.Tensor, gt: torch.Tensor, mask: torch.Tensor) -> Dict[str, torch.Tensor]:
    """The per-sample measures of the module docstring; NaN for samples without a valid step.

    Shapes:
        pred ``[B, K, T, D]``, probs ``[B, K]`` (summing to 1), gt ``[B, T, D]``, mask ``[B, T]`` -> each ``[B]``.
    """
    best = best_modes(pred, gt, mask)  # [B, K]
    top = probs.argmax(-1, keepdim=True)  # [B, 1]
    best_prob = (probs * best.to(probs.dtype)).sum(-1)
    out = {"best_mode_prob": best_prob, "top1_is_best": best.gather(-1, top).squeeze(-1).to(probs.dtype),
           "top1_prob": probs.gather(-1, top).squeeze(-1), "best_mode_nll": -best_prob.clamp_min(PROB_FLOOR).log()}
    valid = mask.any(-1)
    return {k: torch.where(valid, v, torch.full_like(v, float("nan"))) for k, v in out.items()}

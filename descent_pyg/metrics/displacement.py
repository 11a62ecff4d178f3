"""Displacement metrics over K modes, masked to ``[ORG]`` ground-truth steps (docs/format.md §6).

Inputs are future tracks in metres for x/y and normalised altitude for z (the scene schema's ``fut``).
Variants (named, both reported):
    - ``amelia_xyz``: Amelia's number, ``1000 * ||(dx_km, dy_km, dz_norm)||`` = ``||(dx_m, dy_m, 1000 dz_norm)||``.
    - ``xy_2d``: plain planar error in metres.
A sample with no mask-True step gives NaN (as Amelia's mean over an empty set).
The miss rate (not an Amelia metric) flags ``FDE > threshold``; 2 m is a car-scale threshold, so the
default for airports is 100 m.
"""

from __future__ import annotations

from typing import Dict, Sequence

import torch

from descent_pyg.core.keys import EVAL_HORIZONS

VARIANTS = ("amelia_xyz", "xy_2d")
Z_SCALE = 1000.0  # Amelia multiplies its km-based error (with the normalised z inside) by 1000
DEFAULT_MISS_THRESHOLD_M = 100.0


def step_errors(pred: torch.Tensor, gt: torch.Tensor, variant: str = "xy_2d") -> torch.Tensor:
    """Per-step L2 error of every mode.

    Shapes:
        pred ``[B, K, T, D]`` (D >= 2; D >= 3 for ``amelia_xyz``), gt ``[B, T, D]`` -> ``[B, K, T]``.
    """
    diff = pred - gt.unsqueeze(1)  # [B, K, T, D]
    if variant == "xy_2d":
        return diff[..., :2].norm(dim=-1)
    if variant == "amelia_xyz":
        scale = diff.new_tensor([1.0, 1.0, Z_SCALE])
        return (diff[..., :3] * scale).norm(dim=-1)
    raise ValueError(f"unknown metric variant {variant!r}; choose from {VARIANTS}")


def min_ade(pred: torch.Tensor, gt: torch.Tensor, mask: torch.Tensor, variant: str = "xy_2d") -> torch.Tensor:
    """Minimum over modes of the mean error over mask-True steps. ``[B, K, T, D], [B, T, D], [B, T] -> [B]``."""
    err = step_errors(pred, gt, variant)
    m = mask.unsqueeze(1).to(err.dtype)  # [B, 1, T]
    ade = (err * m).sum(-1) / m.sum(-1)  # [B, K]; NaN when no valid step
    return ade.min(dim=1).values


def last_valid_step(mask: torch.Tensor) -> torch.Tensor:
    """Index of the last mask-True step (``cumsum(mask).argmax``, Amelia's rule). ``[B, T] -> [B]``."""
    return torch.cumsum(mask.long(), dim=-1).argmax(dim=-1)


def final_errors(pred: torch.Tensor, gt: torch.Tensor, mask: torch.Tensor, variant: str = "xy_2d") -> torch.Tensor:
    """Every mode's error at the last mask-True step. Shapes as :func:`min_ade` -> ``[B, K]``."""
    err = step_errors(pred, gt, variant)  # [B, K, T]
    idx = last_valid_step(mask)[:, None, None].expand(-1, err.shape[1], 1)
    return err.gather(-1, idx).squeeze(-1)


def min_fde(pred: torch.Tensor, gt: torch.Tensor, mask: torch.Tensor, variant: str = "xy_2d") -> torch.Tensor:
    """Minimum over modes of the error at the last mask-True step. Shapes as :func:`min_ade` -> ``[B]``."""
    fde = final_errors(pred, gt, mask, variant).min(dim=1).values
    return torch.where(mask.any(-1), fde, torch.full_like(fde, float("nan")))


def miss_rate(pred: torch.Tensor, gt: torch.Tensor, mask: torch.Tensor, threshold_m: float = DEFAULT_MISS_THRESHOLD_M,
              variant: str = "xy_2d") -> torch.Tensor:
    """1.0 where minFDE exceeds ``threshold_m`` (0.0 otherwise, NaN without valid step). ``-> [B]``."""
    fde = min_fde(pred, gt, mask, variant)
    return torch.where(torch.isnan(fde), fde, (fde > threshold_m).to(fde.dtype))


def compute_metrics(pred: torch.Tensor, gt: torch.Tensor, mask: torch.Tensor, variants: Sequence[str] = VARIANTS,
                    horizons: Sequence[int] = EVAL_HORIZONS, miss_threshold_m: float = DEFAULT_MISS_THRESHOLD_M,
                    miss_variant: str = "xy_2d") -> Dict[str, torch.Tensor]:
    """All per-sample metrics on the first ``t`` future steps for each horizon ``t``.

    Keys ``<variant>/ade@<t>``, ``<variant>/fde@<t>`` and ``miss@<max t>`` (of ``miss_variant``); values ``[B]``.
    """
    out: Dict[str, torch.Tensor] = {}
    for t in horizons:
        p, g, m = pred[:, :, :t], gt[:, :t], mask[:, :t]
        for v in variants:
            out[f"{v}/ade@{t}"] = min_ade(p, g, m, v)
            out[f"{v}/fde@{t}"] = min_fde(p, g, m, v)
    t_max = max(horizons)
    out[f"miss@{t_max}"] = miss_rate(pred[:, :, :t_max], gt[:, :t_max], mask[:, :t_max], miss_threshold_m, miss_variant)
    return out

"""Fit the mode-confidence calibration (``model/mode_calibration.py``) on held-out scenes after training.

For each speed class of the focal agent, the temperature ``T`` and the bias ``b`` toward modes that travel less
minimise the negative log of the probability the calibrated confidences give to the best modes (the modes whose
error at the last valid step is within ``metrics.confidence.TIE_M`` of the lowest, as ``best_mode_prob`` counts
them): a Nelder-Mead search on ``(log T, b)`` from the identity, with ``log T`` kept in ``[-LOG_T_BOUND,
LOG_T_BOUND]`` and ``|b| <= BIAS_BOUND``. A class with fewer than ``MIN_SCENES`` scenes takes the parameters
fitted on all scenes; the identity is kept where the search does not beat it. With
``model.calibration_speeds_mps`` set, ``descent train`` fits on its validation split, whose focal agents are random
ones, as in the live path, which predicts every agent; ``descent calibrate`` fits any checkpoint.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Tuple

import numpy as np
import torch
from scipy.optimize import minimize
from torch import nn
from torch.utils.data import Dataset
from torch_geometric.loader import DataLoader

from descent_pyg.core import keys as K
from descent_pyg.core.errors import DescentInputError
from descent_pyg.metrics.confidence import best_modes
from descent_pyg.model.mode_calibration import ModeCalibration, calibrated_logits, shortness
from descent_pyg.model.motion_encoder import focal_speed
from descent_pyg.training.checkpoints import load_checkpoint, save_checkpoint
from descent_pyg.training.step import focal_targets

log = logging.getLogger(__name__)

MIN_SCENES = 25
LOG_T_BOUND = 3.0
BIAS_BOUND = 5.0


@dataclass
class CalibrationFit:
    """Per class ``[C]``: the fitted temperatures and biases and the scenes; the mean NLL of the best modes before
    and after (nats, over the fitting scenes)."""

    temperature: List[float]
    distance_bias: List[float]
    scenes: List[int]
    nll_before: float
    nll_after: float


def best_mode_nll(logits: torch.Tensor, best: torch.Tensor) -> torch.Tensor:
    """Mean ``-log`` of the summed probability of the best modes under ``softmax(logits)``.

    Shapes:
        logits ``[N, k]``, best ``[N, k]`` bool (at least one per row) -> scalar.
    """
    logp = torch.log_softmax(logits, -1)
    return -torch.logsumexp(logp.masked_fill(~best, float("-inf")), -1).mean()


def _fit_one(logits: torch.Tensor, short: torch.Tensor, best: torch.Tensor) -> Tuple[float, float]:
    def loss(u: np.ndarray) -> float:
        log_t = float(np.clip(u[0], -LOG_T_BOUND, LOG_T_BOUND))
        b = float(np.clip(u[1], -BIAS_BOUND, BIAS_BOUND))
        t = torch.tensor(math.exp(log_t), dtype=logits.dtype)
        return float(best_mode_nll(calibrated_logits(logits, short, t, torch.tensor(b, dtype=logits.dtype)), best))

    res = minimize(loss, np.zeros(2), method="Nelder-Mead", options={"xatol": 1e-4, "fatol": 1e-7})
    u = np.clip(res.x, [-LOG_T_BOUND, -BIAS_BOUND], [LOG_T_BOUND, BIAS_BOUND])
    return (float(math.exp(u[0])), float(u[1])) if loss(u) < loss(np.zeros(2)) else (1.0, 0.0)


def fit_calibration(logits: torch.Tensor, short: torch.Tensor, best: torch.Tensor, speed_class: torch.Tensor,
                    num_classes: int) -> CalibrationFit:
    """Temperature and bias per class (see the module docstring).

    Shapes:
        logits ``[N, k]`` (uncalibrated), short ``[N, k]`` (:func:`~descent_pyg.model.mode_calibration.shortness`),
        best ``[N, k]`` bool (at least one per row), speed_class ``[N]`` long.
    """
    if logits.shape[0] == 0:
        raise ValueError("no scenes to fit the calibration on")
    logits, short = logits.double(), short.double()
    pooled = _fit_one(logits, short, best)
    params, counts = [], []
    for c in range(num_classes):
        rows = speed_class == c
        n = int(rows.sum())
        params.append(_fit_one(logits[rows], short[rows], best[rows]) if n >= MIN_SCENES else pooled)
        counts.append(n)
    t = torch.tensor([p[0] for p in params], dtype=logits.dtype)[speed_class]
    b = torch.tensor([p[1] for p in params], dtype=logits.dtype)[speed_class]
    return CalibrationFit([p[0] for p in params], [p[1] for p in params], counts, float(best_mode_nll(logits, best)),
                          float(best_mode_nll(calibrated_logits(logits, short, t, b), best)))


@torch.no_grad()
def collect(model: nn.Module, ds: Dataset, batch_size: int) -> tuple:
    """``(logits [N, k], short [N, k], best [N, k], speed [N])`` of the model's modes on every scene of ``ds`` with a
    valid future step, with the calibration switched off (the identity)."""
    calibration: ModeCalibration = model.calibration
    saved = {k: v.clone() for k, v in calibration.state_dict().items()}
    calibration.reset()
    was_training = model.training
    model.eval()
    device = calibration.temperature.device
    logits, short, best, speed = [], [], [], []
    try:
        for batch in DataLoader(ds, batch_size=batch_size, shuffle=False):
            batch = batch.to(device)
            out = model(batch)
            gt, mask = focal_targets(batch)
            agent = batch[K.AGENT]
            keep = mask.any(-1)
            logits.append(out["logits"][keep])
            short.append(shortness(out["loc"])[keep])
            best.append(best_modes(out["loc"], gt, mask)[keep])
            speed.append(focal_speed(agent.hist, agent.hist_mask, out["focal_index"])[keep])
    finally:
        calibration.load_state_dict(saved)
        model.train(was_training)
    return tuple(torch.cat(x).cpu() for x in (logits, short, best, speed))


def calibrate(model: nn.Module, ds: Dataset, batch_size: int) -> CalibrationFit:
    """Fit ``model.calibration`` on ``ds`` and set its parameters."""
    logits, short, best, speed = collect(model, ds, batch_size)
    calibration: ModeCalibration = model.calibration
    fit = fit_calibration(logits, short, best, calibration.speed_class(speed), calibration.num_classes)
    calibration.temperature.copy_(torch.tensor(fit.temperature))  # copy_ keeps the buffers' device and dtype
    calibration.distance_bias.copy_(torch.tensor(fit.distance_bias))
    return fit


def calibrate_into(ckpt: Dict[str, object], model: nn.Module, ds: Dataset, batch_size: int) -> Dict[str, object]:
    """Fit ``model.calibration`` (``model`` holds ``ckpt``'s weights) on ``ds``; ``ckpt`` gets the fitted state dict
    and a ``calibration`` record, which is returned."""
    fit = calibrate(model, ds, batch_size)
    record = {"speed_edges_mps": model.calibration.speed_edges_mps.tolist(), "temperature": fit.temperature,
              "distance_bias": fit.distance_bias, "scenes": fit.scenes, "nll_before": fit.nll_before,
              "nll_after": fit.nll_after}
    ckpt["model"] = model.state_dict()
    ckpt["calibration"] = record
    log.info("calibrated: temperatures %s, distance biases %s over speed classes split at %s m/s (%s scenes), "
             "best-mode NLL %.3f -> %.3f", np.round(fit.temperature, 3).tolist(), np.round(fit.distance_bias, 3).tolist(),
             record["speed_edges_mps"], fit.scenes, fit.nll_before, fit.nll_after)
    return record


def calibrate_checkpoint(path: Path, model: nn.Module, ds: Dataset, batch_size: int) -> Dict[str, object]:
    """Load ``path``'s weights into ``model``, fit its calibration on ``ds`` and write the checkpoint back with the
    fitted temperatures (and a ``calibration`` record); returns that record."""
    ckpt = load_checkpoint(path)
    model.load_state_dict(ckpt["model"])
    record = calibrate_into(ckpt, model, ds, batch_size)
    save_checkpoint(path, ckpt)
    return record


def load_for_calibration(model: nn.Module, weights: Dict[str, torch.Tensor], path: Path) -> None:
    """Load a checkpoint's ``weights`` into ``model`` except its calibration (which is fitted afresh, possibly on
    other speed bands); a checkpoint without one (``model.calibration_speeds_mps: null``) loads too."""
    weights = {k: v for k, v in weights.items() if not k.startswith("calibration.")} if isinstance(weights, dict) else weights
    try:
        missing, unexpected = model.load_state_dict(weights, strict=False)
    except (RuntimeError, TypeError, AttributeError) as exc:
        raise DescentInputError(f"weights do not fit the model of its config ({exc})", file=path, field="model") from None
    stray = [k for k in missing if not k.startswith("calibration.")] + list(unexpected)
    if stray:
        raise DescentInputError(f"weights do not fit the model of its config (keys {stray[:5]})", file=path, field="model")

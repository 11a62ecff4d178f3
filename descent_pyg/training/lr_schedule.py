"""Learning-rate schedules of the training loop.

``plateau`` (the paper's): ReduceLROnPlateau on the validation loss, stepped once per epoch.
``cosine``: cosine annealing from ``train.lr`` to ``train.min_lr`` over the run's budget, set before
every optimiser step. The budget is whichever runs out first of ``max_epochs`` and ``max_minutes``, so a
time-bounded run ends at the floor lr when its deadline comes, instead of stopping at its peak lr in the
middle of a plateau that ReduceLROnPlateau has not yet detected (the usual schedule for a fixed budget,
e.g. Loshchilov and Hutter's SGDR without restarts; QCNet and Forecast-MAE train with cosine schedules).
"""

from __future__ import annotations

import math
from typing import Optional


def budget_fraction(epoch: int, step: int, steps_per_epoch: int, max_epochs: int, elapsed_s: float,
                    budget_s: Optional[float]) -> float:
    """How much of the run's budget is spent, in ``[0, 1]``: the larger of the epoch share
    ``(epoch + step / steps_per_epoch) / max_epochs`` and the time share ``elapsed_s / budget_s``
    (no time share when ``budget_s`` is ``None`` or 0)."""
    by_epochs = (epoch + step / max(steps_per_epoch, 1)) / max(max_epochs, 1)
    by_time = elapsed_s / budget_s if budget_s else 0.0
    return min(1.0, max(0.0, by_epochs, by_time))


def cosine_lr(base_lr: float, min_lr: float, fraction: float) -> float:
    """``min_lr + (base_lr - min_lr) * (1 + cos(pi * fraction)) / 2``: ``base_lr`` at 0, ``min_lr`` at 1."""
    return min_lr + 0.5 * (base_lr - min_lr) * (1.0 + math.cos(math.pi * min(max(fraction, 0.0), 1.0)))

"""Learning-rate schedules of the training loop.

``plateau`` (the paper's): ReduceLROnPlateau on the validation loss, stepped once per epoch.
``cosine``: the lr stays at ``train.lr`` for the first ``train.lr_decay_from`` share of the run's budget,
then follows a cosine down to ``train.min_lr``; set before every optimiser step. The budget is whichever
runs out first of ``max_epochs`` and ``max_minutes``, so a time-bounded run ends at the floor lr when its
deadline comes, instead of stopping at its peak lr in the middle of a plateau that ReduceLROnPlateau has
not yet detected. ``lr_decay_from: 0`` is plain cosine annealing (Loshchilov and Hutter's SGDR without
restarts; QCNet and Forecast-MAE train with cosine schedules); a late start is the constant-then-decay
("warmup-stable-decay") shape used for runs whose length is fixed in advance.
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


def cosine_lr(base_lr: float, min_lr: float, fraction: float, decay_from: float = 0.0) -> float:
    """``base_lr`` up to ``fraction = decay_from``, then ``min_lr + (base_lr - min_lr) * (1 + cos(pi * u)) / 2``
    with ``u = (fraction - decay_from) / (1 - decay_from)``: ``min_lr`` at ``fraction = 1``."""
    u = (fraction - decay_from) / max(1.0 - decay_from, 1e-9)
    return min_lr + 0.5 * (base_lr - min_lr) * (1.0 + math.cos(math.pi * min(max(u, 0.0), 1.0)))

"""The budgeted cosine lr schedule: the budget share, the curve, the config check and a real training run."""

import json
import math

import pytest

from conftest import tiny_config_dict
from descent_pyg.core.config import Config
from descent_pyg.core.errors import DescentInputError
from descent_pyg.training.lr_schedule import budget_fraction, cosine_lr
from descent_pyg.training.run import run_training


def test_budget_share_is_the_larger_of_epochs_and_time():
    assert budget_fraction(0, 0, 10, 4, 0.0, None) == 0.0
    assert budget_fraction(1, 5, 10, 4, 0.0, None) == pytest.approx(1.5 / 4)
    assert budget_fraction(1, 5, 10, 4, 90.0, 100.0) == pytest.approx(0.9)  # the clock runs out first
    assert budget_fraction(3, 9, 10, 4, 1.0, 100.0) == pytest.approx(3.9 / 4)  # the epochs do
    assert budget_fraction(9, 0, 10, 4, 500.0, 100.0) == 1.0  # clamped
    assert budget_fraction(1, 0, 10, 4, 90.0, 0.0) == pytest.approx(0.25)  # max_minutes 0: no time limit


def test_cosine_runs_from_the_peak_to_the_floor_monotonically():
    lrs = [cosine_lr(1e-3, 1e-6, f / 20) for f in range(21)]
    assert lrs[0] == pytest.approx(1e-3) and lrs[-1] == pytest.approx(1e-6)
    assert lrs[10] == pytest.approx((1e-3 + 1e-6) / 2)
    assert all(a > b for a, b in zip(lrs, lrs[1:]))
    assert cosine_lr(1e-3, 1e-6, 1.5) == pytest.approx(1e-6)


def test_late_decay_holds_the_peak_then_follows_the_cosine():
    assert cosine_lr(1e-3, 1e-6, 0.5, decay_from=0.75) == 1e-3
    assert cosine_lr(1e-3, 1e-6, 0.875, decay_from=0.75) == pytest.approx(cosine_lr(1e-3, 1e-6, 0.5))
    assert cosine_lr(1e-3, 1e-6, 1.0, decay_from=0.75) == pytest.approx(1e-6)


def test_unknown_schedule_names_the_field():
    with pytest.raises(DescentInputError, match="train.lr_schedule"):
        Config.from_dict({"train": {"lr_schedule": "step"}})
    with pytest.raises(DescentInputError, match="train.lr_decay_from"):
        Config.from_dict({"train": {"lr_schedule": "cosine", "lr_decay_from": 1.0}})


def test_cosine_training_run_anneals_to_the_floor(sim_root_4days, tmp_path):
    """Three epochs on the tiny simulated root: the lr logged after each epoch falls along the cosine, and the last
    epoch ends one step short of the floor (the validation loss does not touch it, unlike ReduceLROnPlateau)."""
    d = tiny_config_dict(sim_root_4days, tmp_path)
    d["train"].update(lr_schedule="cosine", max_epochs=3, lr=1e-3, min_lr=1e-6)
    record = run_training(Config.from_dict(d))
    rows = [json.loads(x) for x in (tmp_path / "log.jsonl").read_text().splitlines()]
    assert [r["epoch"] for r in rows] == [1, 2, 3] and record["epoch"] == 3
    lrs = [r["lr"] for r in rows]
    assert all(a > b for a, b in zip(lrs, lrs[1:]))
    assert all(math.isfinite(r["train/loss"]) for r in rows)
    assert 1e-6 < lrs[-1] < 1e-4 < lrs[0] < 1e-3  # started below the peak after one epoch, ended near the floor

"""Airport operations of the focal agents (take-off, landing, standing, taxiing) from hand-made 1 Hz tracks, and the
accumulator's further breakdowns."""

import pytest
import torch

from descent_pyg.metrics import OPERATIONS, MetricAccumulator, classify_operation, operation_names


def _profile(speeds) -> torch.Tensor:
    """A straight 1 Hz future ``[F, 3]`` along x whose step lengths are ``speeds`` (m/s)."""
    x = torch.tensor(speeds, dtype=torch.float32).cumsum(0)
    return torch.stack([x, torch.zeros_like(x), torch.zeros_like(x)], -1)


def test_operations_follow_the_speed_rules():
    f = 50
    accelerate = [min(0.5 + 2.0 * t, 60.0) for t in range(f)]           # hold line -> lift-off speed
    wait_then_go = [0.0] * 20 + [2.0 * t for t in range(1, f - 19)]       # standing 20 s, then 60 m/s: take-off
    brake = [max(65.0 - 2.0 * t, 12.0) for t in range(f)]                # landing roll down to exit speed
    rolling = [40.0 + 1.5 * t for t in range(f)]                          # take-off roll under way
    taxi = [10.0] * f
    still = [0.0] * 30 + [3.0] * 20                                       # sets off at taxi speed: standing
    gt = torch.stack([_profile(p) for p in (accelerate, wait_then_go, brake, rolling, taxi, still)])
    mask = torch.ones(6, f, dtype=torch.bool)
    speed = torch.tensor([0.0, 0.0, 66.0, 39.0, 10.0, 0.2])
    assert operation_names(classify_operation(gt, mask, speed)) == ["take-off", "take-off", "landing", "take-off",
                                                                    "taxiing", "standing"]


def test_gaps_in_the_future_are_not_speeds():
    """A step next to a missing one is no speed: a 40 m jump over a gap must not make a taxiing agent take off, and
    the end speed is the last valid step's."""
    steps = [8.0] * 50
    gt = _profile(steps)
    gt[30:] += torch.tensor([40.0, 0.0, 0.0])                             # a jump across the gap at step 29
    mask = torch.ones(1, 50, dtype=torch.bool)
    mask[0, 29] = False
    assert operation_names(classify_operation(gt[None], mask, torch.tensor([8.0]))) == ["taxiing"]
    mask[0, :] = False                                                    # no valid step: falls back on the speed
    assert operation_names(classify_operation(gt[None], mask, torch.tensor([30.0]))) == ["take-off"]
    assert set(OPERATIONS) == {"take-off", "landing", "standing", "taxiing"}


def test_accumulator_keeps_further_breakdowns_and_skips_empty_labels():
    values = {"m": torch.tensor([1.0, 3.0, 5.0, 7.0])}
    acc = MetricAccumulator()
    acc.update(values, "KMDW", "critical", ["turning", "straight", "turning", "turning"],
               {"by_operation": ["landing", "taxiing", "take-off", "landing"],
                "turning_by_operation": ["landing", "", "take-off", "landing"]})
    node = acc.compute()["KMDW"]["critical"]
    assert node["count"] == 4 and node["m"] == pytest.approx(4.0)
    assert node["by_operation"]["landing"] == {"count": 2, "nan_excluded": {"m": 0}, "m": 4.0}
    assert sum(n["count"] for n in node["by_operation"].values()) == 4
    assert set(node["turning_by_operation"]) == {"landing", "take-off"}        # the straight sample is left out
    assert sum(n["count"] for n in node["turning_by_operation"].values()) == node["by_manoeuvre"]["turning"]["count"]
    with pytest.raises(ValueError):
        acc.update(values, "KMDW", "critical", None, {"by_operation": ["landing"]})

"""Manoeuvre classes, the lateral hit, and the per-class breakdown of the accumulator (hand-made tracks)."""

import math

import pytest
import torch

from descent_pyg.metrics import MANOEUVRES, MetricAccumulator, classify_manoeuvre, lateral_hit, manoeuvre_names


def _track(end_x: float, end_y: float, steps: int = 50) -> torch.Tensor:
    """Straight-line future ``[F, 3]`` from the origin to ``(end_x, end_y)``."""
    s = torch.linspace(1.0 / steps, 1.0, steps)[:, None]
    return torch.cat([s * torch.tensor([end_x, end_y]), torch.zeros(steps, 1)], -1)


def test_classes_are_disjoint_and_follow_the_definitions():
    gt = torch.stack([_track(200, 60), _track(200, -40), _track(30, 0), _track(5, 3), _track(300, 80), _track(0, 0)])
    mask = torch.ones(6, 50, dtype=torch.bool)
    mask[1, 10:] = False       # the last valid step of sample 1 is index 9: y = -8 m, so straight
    speed = torch.tensor([8.0, 8.0, 0.5, 0.5, 0.2, 1.0])
    names = manoeuvre_names(classify_manoeuvre(gt, mask, speed))
    # turning wins over starting (sample 4 starts from standstill but ends 80 m to the side); 1 m/s is moving
    assert names == ["turning", "straight", "starting", "stationary", "turning", "straight"]
    assert set(names) <= set(MANOEUVRES)


def test_lateral_hit_uses_max_of_25_m_and_30_percent():
    gt = torch.stack([_track(200, 100), _track(200, 100), _track(200, 20)])
    pred = torch.zeros(3, 2, 50, 3)
    pred[0, 1] = _track(200, 71)   # |71 - 100| = 29 <= 30 % of 100
    pred[1, 0] = _track(200, 69)   # 31 > 30: miss
    pred[2, 1] = _track(200, -4)   # |-4 - 20| = 24 <= 25 m
    mask = torch.ones(3, 50, dtype=torch.bool)
    assert lateral_hit(pred, gt, mask).tolist() == [1.0, 0.0, 1.0]
    mask[0] = False
    assert math.isnan(lateral_hit(pred, gt, mask)[0].item())


def test_accumulator_breaks_down_by_class():
    values = {"m": torch.tensor([1.0, 3.0, 5.0, float("nan")])}
    acc = MetricAccumulator()
    acc.update(values, ["KMDW", "KMDW", "KBOS", "KMDW"], "critical", ["turning", "straight", "turning", "turning"])
    res = acc.compute()
    node = res["all"]["critical"]
    assert node["count"] == 4 and node["m"] == pytest.approx(3.0)
    assert node["by_manoeuvre"]["turning"]["count"] == 3 and node["by_manoeuvre"]["turning"]["m"] == pytest.approx(3.0)
    assert node["by_manoeuvre"]["turning"]["nan_excluded"]["m"] == 1
    assert res["KMDW"]["critical"]["by_manoeuvre"]["straight"] == {"count": 1, "nan_excluded": {"m": 0}, "m": 3.0}
    assert "by_manoeuvre" not in MetricAccumulator().compute().get("all", {})
    with pytest.raises(ValueError):
        acc.update(values, "KMDW", "critical", ["turning"])

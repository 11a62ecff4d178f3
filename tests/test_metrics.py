"""Metrics: hand-computed minADE/minFDE, variants, miss rate, accumulator, mode confidences."""

import math

import pytest
import torch

from descent_pyg.metrics import MetricAccumulator, compute_metrics, confidence_measures, min_ade, min_fde, miss_rate


def _case() -> tuple:
    gt = torch.zeros(1, 4, 3)
    pred = torch.zeros(1, 2, 4, 3)
    pred[0, 0, :, 0] = torch.tensor([3.0, 3.0, 3.0, 30.0])      # mode 0: 3 m off, 30 m at the end
    pred[0, 1, :, 1] = torch.tensor([4.0, 4.0, 4.0, 4.0])       # mode 1: 4 m off everywhere
    mask = torch.tensor([[True, True, False, False]])
    return pred, gt, mask


def test_min_ade_fde_masked() -> None:
    pred, gt, mask = _case()
    assert min_ade(pred, gt, mask).item() == pytest.approx(3.0)
    assert min_fde(pred, gt, mask).item() == pytest.approx(3.0)  # last mask-True step is index 1
    full = torch.ones(1, 4, dtype=torch.bool)
    assert min_ade(pred, gt, full).item() == pytest.approx(4.0)  # mode 0: (3+3+3+30)/4 = 9.75
    assert min_fde(pred, gt, full).item() == pytest.approx(4.0)


def test_amelia_xyz_scales_z() -> None:
    pred, gt, mask = _case()
    pred[0, :, :, 2] = 0.004                                     # normalised z error 0.004 -> 4 "m"
    assert min_ade(pred, gt, mask, "amelia_xyz").item() == pytest.approx(5.0)  # hypot(3, 4)
    assert min_ade(pred, gt, mask, "xy_2d").item() == pytest.approx(3.0)


def test_nan_without_valid_step_and_miss_rate() -> None:
    pred, gt, _ = _case()
    none = torch.zeros(1, 4, dtype=torch.bool)
    assert math.isnan(min_ade(pred, gt, none).item()) and math.isnan(min_fde(pred, gt, none).item())
    full = torch.ones(1, 4, dtype=torch.bool)
    assert miss_rate(pred, gt, full, threshold_m=3.5).item() == 1.0
    assert miss_rate(pred, gt, full, threshold_m=4.5).item() == 0.0


def test_horizons_and_accumulator() -> None:
    pred = torch.zeros(3, 1, 50, 3)
    pred[..., 0] = torch.arange(50.0)                            # error grows 1 m per step
    gt, mask = torch.zeros(3, 50, 3), torch.ones(3, 50, dtype=torch.bool)
    mask[2] = False
    out = compute_metrics(pred, gt, mask)
    assert out["xy_2d/ade@20"][0].item() == pytest.approx(9.5) and out["xy_2d/fde@20"][0].item() == 19.0
    assert out["xy_2d/ade@50"][1].item() == pytest.approx(24.5) and out["miss@50"][0].item() == 0.0
    acc = MetricAccumulator()
    acc.update(out, ["KBOS", "KSFO", "KBOS"], "random")
    res = acc.compute()
    assert res["KBOS"]["random"]["xy_2d/fde@50"] == 49.0 and res["KBOS"]["random"]["count"] == 2
    assert res["KBOS"]["random"]["nan_excluded"]["xy_2d/fde@50"] == 1
    assert res["all"]["random"]["xy_2d/ade@20"] == pytest.approx(9.5) and res["all"]["random"]["count"] == 3


def test_confidence_measures_name_the_best_mode_and_its_probability():
    gt = torch.zeros(3, 4, 3)
    gt[..., 0] = torch.arange(1.0, 5.0) * 10.0  # 40 m straight ahead at the last step
    pred = torch.zeros(3, 2, 4, 3)
    pred[:, 0, :, 0] = gt[0, :, 0]  # mode 0 follows the ground truth
    pred[:, 1, :, 0] = gt[0, :, 0] * 2.0  # mode 1 runs twice as far
    probs = torch.tensor([[0.7, 0.3], [0.2, 0.8], [0.5, 0.5]])
    mask = torch.ones(3, 4, dtype=torch.bool)
    mask[2] = False  # no valid step: NaN
    out = confidence_measures(pred, probs, gt, mask)
    torch.testing.assert_close(out["best_mode_prob"][:2], torch.tensor([0.7, 0.2]))
    torch.testing.assert_close(out["top1_is_best"][:2], torch.tensor([1.0, 0.0]))
    torch.testing.assert_close(out["top1_prob"][:2], torch.tensor([0.7, 0.8]))
    torch.testing.assert_close(out["best_mode_nll"][:2], -torch.tensor([0.7, 0.2]).log())
    assert all(torch.isnan(v[2]) for v in out.values())
    mask[1, 2:] = False  # the best mode is judged at the last valid step (step 1): there mode 1 is exact
    pred[1, 0, 1, 0] = gt[1, 1, 0] + 5.0
    pred[1, 1, 1, 0] = gt[1, 1, 0]
    assert float(confidence_measures(pred, probs, gt, mask)["top1_is_best"][1]) == 1.0

    same = pred.clone()
    same[:, 1] = same[:, 0] + 0.5  # two modes that end 0.5 m apart are both best: their probabilities add up
    tied = confidence_measures(same, probs, gt, torch.ones(3, 4, dtype=torch.bool))
    torch.testing.assert_close(tied["best_mode_prob"], torch.ones(3))
    torch.testing.assert_close(tied["top1_is_best"], torch.ones(3))
    torch.testing.assert_close(tied["best_mode_nll"], torch.zeros(3))
    zero = confidence_measures(pred, torch.tensor([[0.0, 1.0]] * 3), gt, torch.ones(3, 4, dtype=torch.bool))
    assert torch.isfinite(zero["best_mode_nll"]).all()  # floored: a best mode at probability 0 scores -log 1e-6

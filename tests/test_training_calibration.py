"""Confidence calibration: the calibration module, the per-class fit (known parameters recovered), and (in
test_training.py) the fitted checkpoint of a real training run."""

import pytest
import torch

from descent_pyg.core.config import Config
from descent_pyg.core.errors import DescentInputError
from descent_pyg.model.mode_calibration import DISTANCE_SCALE_M, ModeCalibration, calibrated_logits, shortness
from descent_pyg.training.calibration import MIN_SCENES, best_mode_nll, fit_calibration


def test_calibration_module_by_speed_class_in_eval_mode_only():
    m = ModeCalibration([1.0, 15.0])
    speed = torch.tensor([0.0, 0.99, 1.0, 14.9, 15.0, 60.0])
    assert m.speed_class(speed).tolist() == [0, 0, 1, 1, 2, 2]
    logits = torch.randn(6, 2)
    loc = torch.zeros(6, 2, 5, 3)
    loc[:, 1, -1, 0] = 3.0 * DISTANCE_SCALE_M  # mode 1 ends 30 m ahead, mode 0 stays
    assert torch.equal(m.eval()(logits, speed, loc), logits)  # the identity until fitted
    m.temperature.copy_(torch.tensor([0.5, 2.0, 4.0]))
    m.distance_bias.copy_(torch.tensor([1.0, 0.0, -1.0]))
    assert torch.equal(m.train()(logits, speed, loc), logits)
    out = m.eval()(logits, speed, loc)
    t = torch.tensor([0.5, 0.5, 2.0, 2.0, 4.0, 4.0])
    b = torch.tensor([1.0, 1.0, 0.0, 0.0, -1.0, -1.0])
    torch.testing.assert_close(out[:, 0], logits[:, 0] / t)  # a mode that stays has s = 0
    torch.testing.assert_close(out[:, 1], logits[:, 1] / t - b * torch.log(torch.tensor(4.0)))
    torch.testing.assert_close(shortness(loc)[:, 1], torch.full((6,), -float(torch.log(torch.tensor(4.0)))))
    assert set(dict(m.named_buffers())) == {"speed_edges_mps", "temperature", "distance_bias"}
    m.reset()
    assert torch.equal(m(logits, speed, loc), logits)
    with pytest.raises(ValueError, match="ascending"):
        ModeCalibration([15.0, 1.0])
    with pytest.raises(DescentInputError, match="model.calibration_speeds_mps"):
        Config.from_dict({"model": {"calibration_speeds_mps": [1.0, 1.0]}})


def _draws(n: int, temperature: float, bias: float, gen: torch.Generator) -> tuple:
    """Logits and shortness of 4 modes, and one best mode per row drawn from softmax(logits / T + b * s)."""
    logits = 2.0 * torch.randn(n, 4, generator=gen, dtype=torch.float64)
    short = -torch.log1p(30.0 * torch.rand(n, 4, generator=gen, dtype=torch.float64))
    p = torch.softmax(calibrated_logits(logits, short, torch.tensor(temperature), torch.tensor(bias)), -1)
    label = torch.multinomial(p, 1, generator=gen).squeeze(-1)
    return logits, short, torch.nn.functional.one_hot(label, 4).bool()


def _stack(parts):
    cls = torch.cat([torch.full((len(p[0]),), c) for c, p in enumerate(parts)])
    return [torch.cat([p[i] for p in parts]) for i in range(3)] + [cls]


def test_fit_recovers_known_parameters_per_class_and_pools_small_classes():
    gen = torch.Generator().manual_seed(0)
    logits, short, best, cls = _stack([_draws(4000, 0.5, 0.0, gen), _draws(4000, 2.0, 1.5, gen),
                                       _draws(MIN_SCENES - 1, 1.0, 0.0, gen)])
    fit = fit_calibration(logits, short, best, cls, 3)
    assert fit.scenes == [4000, 4000, MIN_SCENES - 1]
    assert fit.temperature[0] == pytest.approx(0.5, rel=0.1) and fit.distance_bias[0] == pytest.approx(0.0, abs=0.2)
    assert fit.temperature[1] == pytest.approx(2.0, rel=0.15) and fit.distance_bias[1] == pytest.approx(1.5, abs=0.25)
    pooled = fit_calibration(logits, short, best, torch.zeros_like(cls), 1)
    assert (fit.temperature[2], fit.distance_bias[2]) == pytest.approx((pooled.temperature[0], pooled.distance_bias[0]))
    assert fit.nll_after < fit.nll_before - 0.05
    assert fit.nll_before == pytest.approx(float(best_mode_nll(logits, best)))


def test_fit_keeps_the_identity_where_the_confidences_are_already_calibrated():
    gen = torch.Generator().manual_seed(1)
    logits, short, best = _draws(20000, 1.0, 0.0, gen)
    fit = fit_calibration(logits, short, best, torch.zeros(len(logits), dtype=torch.long), 1)
    assert fit.temperature[0] == pytest.approx(1.0, abs=0.05) and fit.distance_bias[0] == pytest.approx(0.0, abs=0.1)
    assert fit.nll_after <= fit.nll_before
    tied = best | torch.roll(best, 1, -1)  # two best modes per row count together
    assert float(best_mode_nll(logits, tied)) < float(best_mode_nll(logits, best))
    with pytest.raises(ValueError, match="no scenes"):
        fit_calibration(logits[:0], short[:0], best[:0], torch.zeros(0, dtype=torch.long), 1)

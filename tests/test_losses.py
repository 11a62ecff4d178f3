"""DESCENT losses: winner-takes-all selection, NLL, cross-entropy, SDF map compliance, masking edge cases."""

from __future__ import annotations

import dataclasses
import math

import pytest
import torch

from descent_pyg.core.config import LossConfig
from descent_pyg.core.errors import DescentInputError
from descent_pyg.losses import Raster, RasterSet, best_mode, compute_losses

B, K, F = 3, 4, 6
RES = 5.0


def _runway_raster() -> Raster:
    """Distance (m) to a straight centreline along x (y = 0), 5 m cells covering x, y in [-500, 500]."""
    n = int(1000 / RES) + 1
    ys = torch.arange(n, dtype=torch.float32) * RES - 500.0
    grid = ys.abs()[None, :].expand(n, n).contiguous()  # value depends on y (the column index) only
    return Raster(grid, torch.tensor([-500.0, -500.0]), RES)


def _out(loc: torch.Tensor, var: float = 4.0) -> dict:
    return {
        "loc": loc,
        "var": torch.full_like(loc, var),
        "logits": torch.zeros(loc.shape[:2]),
        "focal_pos": torch.zeros(loc.shape[0], 2),
        "focal_yaw": torch.zeros(loc.shape[0]),
    }


def test_best_mode_uses_valid_xy_steps_only():
    target = torch.zeros(1, F, 3)
    loc = torch.zeros(1, 2, F, 3)
    loc[0, 0, :, 2] = 100.0  # huge z error: ignored by the selection
    loc[0, 0, 0, :2] = 5.0
    loc[0, 1, :, :2] = 0.5
    loc[0, 1, -1, :2] = 50.0  # mode 1 is bad only at an invalid step
    mask = torch.ones(1, F, dtype=torch.bool)
    mask[0, -1] = False
    best, ade = best_mode(loc, target, mask)
    assert int(best) == 1
    assert float(ade[0, 0]) == pytest.approx(5 * math.sqrt(2) / (F - 1), rel=1e-5)


def test_nll_and_cross_entropy_match_hand_computation():
    target = torch.zeros(1, F, 3)
    loc = torch.zeros(1, 2, F, 3)
    loc[0, 1] = 3.0  # mode 0 is exact and wins
    out = _out(loc, var=4.0)
    out["logits"] = torch.tensor([[0.0, math.log(3.0)]])
    mask = torch.ones(1, F, dtype=torch.bool)
    losses = compute_losses(out, target, mask, LossConfig(reg_weight=0.0))
    assert float(losses["nll"]) == pytest.approx(3 * 0.5 * (math.log(2 * math.pi) + math.log(4.0)), rel=1e-5)
    assert float(losses["cls"]) == pytest.approx(-math.log(1 / 4), rel=1e-5)
    assert float(losses["min_ade"]) == 0.0
    assert float(losses["total"]) == pytest.approx(float(losses["nll"] + losses["cls"]), rel=1e-5)


def test_regression_term_matches_hand_computation():
    """Smooth-L1 of the best mode's x, y error / reg_scale_m: quadratic below the scale, linear above."""
    target = torch.zeros(1, F, 3)
    loc = torch.zeros(1, 2, F, 3)
    loc[0, 0, :, 0] = 5.0  # best mode: 5 m off in x at every step -> 0.5 * 0.5^2 per step
    loc[0, 0, -1, 0] = 30.0  # ... except the last step, 30 m off -> 3 - 0.5 (but that step is masked)
    loc[0, 1] = 100.0
    mask = torch.ones(1, F, dtype=torch.bool)
    mask[0, -1] = False
    cfg = LossConfig(reg_scale_m=10.0)
    losses = compute_losses(_out(loc, var=1.0), target, mask, cfg)
    assert float(losses["reg"]) == pytest.approx(0.5 * 0.5**2, rel=1e-5)
    mask[0, -1] = True
    losses = compute_losses(_out(loc, var=1.0), target, mask, cfg)
    assert int(best_mode(loc, target, mask)[0]) == 0
    assert float(losses["reg"]) == pytest.approx(((F - 1) * 0.125 + 2.5) / F, rel=1e-5)
    total = cfg.nll_weight * losses["nll"] + cfg.cls_weight * losses["cls"] + cfg.reg_weight * losses["reg"]
    assert float(losses["total"]) == pytest.approx(float(total), rel=1e-5)
    off = compute_losses(_out(loc, var=1.0), target, mask, dataclasses.replace(cfg, reg_weight=0.0))
    assert float(off["total"]) == pytest.approx(float(losses["nll"] + losses["cls"]), rel=1e-5)


def test_all_masked_samples_contribute_nothing_and_stay_finite():
    torch.manual_seed(0)
    loc = torch.randn(B, K, F, 3, requires_grad=True)
    target = torch.randn(B, F, 3)
    target[0] = float("nan")  # invalid steps may hold garbage
    mask = torch.ones(B, F, dtype=torch.bool)
    mask[0] = False
    sdf = [_runway_raster()]
    cfg = LossConfig()
    full = compute_losses(_out(loc), target, mask, cfg, sdf=sdf)
    assert all(bool(torch.isfinite(v).all()) for v in full.values())
    full["total"].backward()
    assert bool(torch.isfinite(loc.grad).all()) and bool((loc.grad[0] == 0).all())
    rest = compute_losses(_out(loc[1:]), target[1:], mask[1:], cfg, sdf=sdf)
    assert float(full["total"].detach()) == pytest.approx(float(rest["total"].detach()), rel=1e-5)
    none = compute_losses(_out(loc), target, torch.zeros(B, F, dtype=torch.bool), cfg, sdf=sdf)
    assert float(none["total"].detach()) == 0.0 and float(none["num_valid"]) == 0.0
    none["total"].backward()


def test_tiny_variances_are_clamped():
    loc = torch.zeros(1, 1, F, 3, requires_grad=True)
    out = _out(loc, var=0.0)
    losses = compute_losses(out, torch.ones(1, F, 3), torch.ones(1, F, dtype=torch.bool), LossConfig())
    assert bool(torch.isfinite(losses["total"]))
    losses["total"].backward()
    assert bool(torch.isfinite(loc.grad).all())


def _sdf_grad(lateral_m: float, cfg: LossConfig, yaw: float = 0.0) -> torch.Tensor:
    """Gradient of the SDF term w.r.t. predictions at ``lateral_m`` from the centreline (world frame)."""
    loc = torch.zeros(1, K, F, 3)
    loc[..., 0] = torch.linspace(-100, 100, F)
    loc[..., 1] = lateral_m
    loc.requires_grad_(True)
    out = _out(loc)
    out["focal_yaw"] = torch.tensor([yaw])
    sdf_only = dataclasses.replace(cfg, nll_weight=0.0, cls_weight=0.0, reg_weight=0.0, sdf_weight=1.0)
    losses = compute_losses(out, torch.zeros(1, F, 3), torch.ones(1, F, dtype=torch.bool), sdf_only, sdf=[_runway_raster()])
    losses["total"].backward()
    return losses["sdf"], loc.grad


def test_sdf_gradient_zero_inside_free_band_nonzero_off_map():
    cfg = LossConfig(sdf_free_m=10.0)
    inside, g_in = _sdf_grad(3.0, cfg)
    assert float(inside) == 0.0 and bool((g_in == 0).all())
    off, g_off = _sdf_grad(60.0, cfg)
    assert float(off) == pytest.approx(50.0, rel=1e-4)
    assert bool((g_off[..., 1] > 0).all()) and bool((g_off[..., 0] == 0).all())


def test_sdf_uses_the_focal_pose():
    # Rotated by 90 degrees, focal-frame x runs along world y: points at focal x = 60 m are 60 m off.
    cfg = LossConfig(sdf_free_m=10.0)
    on_map, _ = _sdf_grad(0.0, cfg, yaw=0.0)
    rotated, g = _sdf_grad(0.0, cfg, yaw=math.pi / 2)
    assert float(on_map) < float(rotated)
    assert bool((g[..., 0].abs().sum() > 0))


def test_sdf_per_airport_rasters_and_missing_raster():
    loc = torch.zeros(2, K, F, 3)
    loc[..., 1] = 60.0
    out = _out(loc)
    cfg = dataclasses.replace(LossConfig(sdf_free_m=10.0), nll_weight=0.0, cls_weight=0.0, reg_weight=0.0, sdf_weight=1.0)
    target, mask = torch.zeros(2, F, 3), torch.ones(2, F, dtype=torch.bool)
    rasters = RasterSet([None, _runway_raster()])
    both = compute_losses(out, target, mask, cfg, sdf=rasters, airport_idx=torch.tensor([1, 1]))
    one = compute_losses(out, target, mask, cfg, sdf=rasters, airport_idx=torch.tensor([0, 1]))
    assert float(both["sdf"]) == pytest.approx(50.0, rel=1e-4)
    assert float(one["sdf"]) == pytest.approx(25.0, rel=1e-4)

    def lookup(xy: torch.Tensor, airport_idx: torch.Tensor):
        return rasters(xy, airport_idx)

    via_callable = compute_losses(out, target, mask, cfg, sdf=lookup, airport_idx=torch.tensor([0, 1]))
    assert float(via_callable["sdf"]) == pytest.approx(float(one["sdf"]))
    with pytest.raises(ValueError, match="airport index"):
        compute_losses(out, target, mask, cfg, sdf=rasters, airport_idx=torch.tensor([0, 2]))


def test_sdf_best_mode_only():
    loc = torch.zeros(1, K, F, 3)
    loc[0, 1:, :, 1] = 60.0  # only the non-best modes are off the map
    cfg = dataclasses.replace(LossConfig(sdf_free_m=10.0), nll_weight=0.0, cls_weight=0.0, reg_weight=0.0, sdf_weight=1.0)
    args = (_out(loc), torch.zeros(1, F, 3), torch.ones(1, F, dtype=torch.bool))
    all_modes = compute_losses(*args, cfg, sdf=[_runway_raster()])
    best_only = compute_losses(*args, dataclasses.replace(cfg, sdf_best_mode_only=True), sdf=[_runway_raster()])
    assert float(all_modes["sdf"]) == pytest.approx(50.0 * (K - 1) / K, rel=1e-4)
    assert float(best_only["sdf"]) == 0.0


def test_route_winner_takes_the_candidate_on_the_ground_truths_route():
    """Two routes (straight on, and a left turn after 20 m), two candidates each; the ground truth turns left.
    The straight candidate ending nearest to the ground truth by displacement loses to the turning ones, and
    the better of the two turning candidates wins."""
    from descent_pyg.losses.route_assignment import route_distance, route_winner

    s = torch.arange(0, 200, 10.0)
    straight = torch.stack([s, torch.zeros_like(s)], -1)
    left = torch.stack([s.clamp(max=20.0), (s - 20.0).clamp(min=0.0)], -1)
    routes = torch.stack([straight, left])[None]  # [1, R=2, M, 2]
    t = torch.arange(1, 51, dtype=torch.float32)
    along = t * 2.0
    gt = torch.stack([along.clamp(max=20.0), (along - 20.0).clamp(min=0.0), torch.zeros_like(t)], -1)[None]
    mask = torch.ones(1, 50, dtype=torch.bool)
    dist = route_distance(routes, gt, mask)
    assert float(dist[0, 1]) < 1e-4 < float(dist[0, 0])
    ade = torch.tensor([[10.0, 40.0, 30.0, 20.0]])  # candidates 0-1 on the straight route, 2-3 on the left one
    assert int(route_winner(routes, ade, gt, mask, tol_m=2.0)[0]) == 3
    assert int(best_mode(torch.zeros(1, 4, 50, 3), gt, mask)[0][0]) == 0  # by displacement alone: a tie, first


def test_confidence_target_spreads_over_the_winners_slot_on_coinciding_routes():
    """Three routes: straight, a left turn after 20 m, and a second left route that coincides with the first
    for 200 m (they part beyond the ground truth). The winner is slot 1 of route 1; its equivalents are slot 1
    of routes 1 and 2, and the cross-entropy is -log of their summed probability."""
    from descent_pyg.losses.route_assignment import route_assignment

    s = torch.arange(0, 200, 10.0)
    straight = torch.stack([s, torch.zeros_like(s)], -1)
    left = torch.stack([s.clamp(max=20.0), (s - 20.0).clamp(min=0.0)], -1)
    routes = torch.stack([straight, left, left.clone()])[None]  # [1, R=3, M, 2]
    along = torch.arange(1, 51, dtype=torch.float32) * 2.0
    gt = torch.stack([along.clamp(max=20.0), (along - 20.0).clamp(min=0.0), torch.zeros_like(along)], -1)[None]
    mask = torch.ones(1, 50, dtype=torch.bool)
    ade = torch.tensor([[10.0, 40.0, 30.0, 20.0, 31.0, 25.0]])  # 2 slots per route
    winner, equivalent = route_assignment(routes, ade, gt, mask, tol_m=2.0)
    assert int(winner[0]) == 3 and equivalent[0].tolist() == [False, False, False, True, False, True]
    out = {"loc": torch.zeros(1, 6, 50, 3), "var": torch.ones(1, 6, 50, 3), "logits": torch.tensor([[0.0, 1.0, 2.0, 0.5, -1.0, 0.3]]),
           "route_pts": routes}
    out["loc"][..., :2] = gt[:, None, :, :2] + ade[..., None, None]  # displacement equals ade
    p = out["logits"].softmax(-1)[0]
    both = compute_losses(out, gt, mask, LossConfig(cls_target="equivalents"))["cls"]
    alone = compute_losses(out, gt, mask, LossConfig(cls_target="winner"))["cls"]
    assert float(both) == pytest.approx(-math.log(float(p[3] + p[5])), rel=1e-5)
    assert float(alone) == pytest.approx(-math.log(float(p[3])), rel=1e-5)
    with pytest.raises(DescentInputError, match="loss.cls_target"):
        compute_losses(out, gt, mask, LossConfig(cls_target="route"))

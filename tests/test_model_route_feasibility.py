"""Route feasibility features (model/route_feasibility.py): the arc to a route's first turn, the braking it needs and
the braking the focal agent shows, on hand-made routes and on real KMDW batches; and that a decoder with them
predicts differently when only the focal agent's braking changes."""

from __future__ import annotations

import math

import pytest
import torch
from torch_geometric.loader import DataLoader

from descent_pyg.core.config import Config
from descent_pyg.core.keys import AGENT
from descent_pyg.data.dataset import AmeliaSceneDataset
from descent_pyg.model.route_decoder import routes_dense
from descent_pyg.model.route_feasibility import (ACCEL_WINDOW_S, FEASIBILITY_FEATURES, HIST_SPEED, TURN_SPEED_MPS,
                                                 feasibility_features, first_turn_arc, focal_speed_accel)
from descent_pyg.model.tokens import focal_index
from descent_pyg.training.run import build_model


def _l_route(turn_at_m: float, length_m: float = 300.0, spacing: float = 10.0) -> torch.Tensor:
    """A route along +x that turns left by 90 degrees at ``turn_at_m``: ``[M, 2]``."""
    s = torch.arange(0.0, length_m, spacing)
    x = torch.where(s <= turn_at_m, s, torch.full_like(s, turn_at_m))
    y = torch.where(s <= turn_at_m, torch.zeros_like(s), s - turn_at_m)
    return torch.stack([x, y], -1)


def test_first_turn_arc_finds_the_turn_and_the_length_of_a_straight_route():
    straight = torch.stack([torch.arange(0.0, 300.0, 10.0), torch.zeros(30)], -1)
    pts = torch.stack([_l_route(100.0), _l_route(200.0), straight]).unsqueeze(0)  # [1, 3, 30, 2]
    arc = first_turn_arc(pts, 10.0)
    assert arc.tolist() == [[100.0, 200.0, 290.0]]


def test_needed_braking_matches_the_kinematics():
    pts = _l_route(100.0).view(1, 1, -1, 2)
    v, a = 20.0, -1.5
    f = feasibility_features(pts, torch.tensor([[v, a]]), 10.0)
    assert f.shape == (1, 1, FEASIBILITY_FEATURES)
    need = (v * v - TURN_SPEED_MPS ** 2) / (2 * 100.0)  # 1.5 m/s^2
    assert f[0, 0, 1].item() == pytest.approx(need)
    assert f[0, 0, 2].item() == pytest.approx(1.5)  # the agent brakes that hard
    assert f[0, 0, 3].item() == pytest.approx(0.0, abs=1e-6)  # so the turn fits
    stop = v * v / (2 * 1.5)
    assert f[0, 0, 4].item() == pytest.approx(math.log1p(stop / 100.0), rel=1e-5)
    slow = feasibility_features(pts, torch.tensor([[5.0, 0.0]]), 10.0)  # below the turn speed: no braking needed
    assert slow[0, 0, 1].item() == 0.0 and slow[0, 0, 2].item() == 0.0


def _config(root) -> Config:
    return Config.from_dict({
        "data": {"data_root": str(root), "airports": ["KMDW"], "scene_stride": 20, "focal": "critical"},
        "sampler": {"forward_depth": {"taxiway": 4, "runway": 4, "hold_line": 4}, "backward_depth": 1},
        "routes": {"num_routes": 6, "num_points": 60},
        "model": {"decoder": "route", "hidden_dim": 32, "num_heads": 2, "motion_layers": 1, "scene_layers": 1,
                  "decoder_depth": 1, "dropout": 0.0, "route_feasibility": True},
    })


@pytest.fixture(scope="module")
def batch_and_cfg(sim_root_4days):
    cfg = _config(sim_root_4days)
    ds = AmeliaSceneDataset(cfg, "val")
    return next(iter(DataLoader([ds[i] for i in range(min(6, len(ds)))], batch_size=6))), cfg


def test_focal_speed_and_braking_come_from_the_focal_history(batch_and_cfg):
    batch, _ = batch_and_cfg
    f = focal_index(batch)
    speed = batch[AGENT].hist[f, :, HIST_SPEED]
    ok = batch[AGENT].hist_mask[f, -1] & batch[AGENT].hist_mask[f, -1 - ACCEL_WINDOW_S]
    got = focal_speed_accel(batch)
    torch.testing.assert_close(got[:, 0], speed[:, -1])
    want = torch.where(ok, (speed[:, -1] - speed[:, -1 - ACCEL_WINDOW_S]) / ACCEL_WINDOW_S, torch.zeros_like(got[:, 1]))
    torch.testing.assert_close(got[:, 1], want)
    pts, _ = routes_dense(batch)
    feats = feasibility_features(pts, got, batch_and_cfg[1].routes.spacing_m)
    assert feats.shape[:2] == pts.shape[:2] and bool(torch.isfinite(feats).all())


def test_the_features_reach_the_goal_distribution(batch_and_cfg):
    """Harder braking changes the features, and the decoder's goals depend on its feasibility branch: silencing the
    branch's output layer changes them."""
    batch, cfg = batch_and_cfg
    torch.manual_seed(0)
    net = build_model(cfg).eval()
    f = focal_index(batch)
    other = batch.clone()
    hist = other[AGENT].hist.clone()
    hist[f, -1, HIST_SPEED] = (hist[f, -1 - ACCEL_WINDOW_S, HIST_SPEED] - 6.0).clamp_min(0.0)
    other[AGENT].hist = hist
    pts = routes_dense(batch)[0]
    with torch.no_grad():
        feats_a = feasibility_features(pts, focal_speed_accel(batch), cfg.routes.spacing_m)
        feats_b = feasibility_features(pts, focal_speed_accel(other), cfg.routes.spacing_m)
        assert not torch.allclose(feats_a[..., 2], feats_b[..., 2])  # the braking shown
        before = net(batch)["goal_logits"]
        last = net.decoder.feasibility.net[-1]
        last.weight.zero_()
        last.bias.zero_()
        after = net(batch)["goal_logits"]
    assert not torch.allclose(before, after, atol=1e-5)

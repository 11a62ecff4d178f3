"""Kinematic speed anchors of the route decoder (model/route_kinematics.py)."""

from __future__ import annotations

import math

import torch

from descent_pyg.model.route_kinematics import SpeedAnchors, anchor_arcs, braking_envelope, curvature_speed_cap

SPACING = 10.0


def _routes() -> torch.Tensor:
    """A straight route and one that turns 90 degrees left after 200 m, 160 points 10 m apart. ``[1, 2, 160, 2]``."""
    s = torch.arange(160, dtype=torch.float32) * SPACING
    straight = torch.stack([s, torch.zeros_like(s)], -1)
    turn = torch.where((s <= 200)[:, None], straight, torch.stack([torch.full_like(s, 200.0), s - 200.0], -1))
    return torch.stack([straight, turn])[None]


def test_curvature_cap_is_open_on_straights_and_sqrt_a_r_in_the_turn():
    cap = curvature_speed_cap(_routes(), SPACING, lat_accel=1.0, window_m=20.0, v_min=2.0)[0]
    assert bool((cap[0] == 100.0).all())  # straight: the ground-speed ceiling
    # a 90-degree turn spread over the +-20 m window: kappa = (pi / 2) / 40 m, cap = sqrt(1 / kappa) ~ 5.05 m/s
    assert math.isclose(float(cap[1, 20]), math.sqrt(40.0 / (math.pi / 2)), rel_tol=1e-3)
    assert bool((cap[1, :18] == 100.0).all()) and bool((cap[1, 23:] == 100.0).all())


def test_braking_envelope_equals_the_backward_recursion():
    torch.manual_seed(0)
    cap = torch.rand(3, 5, 160) * 30 + 2
    ref = cap.clone()
    for i in range(158, -1, -1):
        ref[..., i] = torch.minimum(ref[..., i], (ref[..., i + 1].square() + 2 * 1.2 * SPACING).sqrt())
    assert torch.allclose(braking_envelope(cap, SPACING, 1.2), ref, atol=1e-3)


def test_anchor_slots_keep_speed_reach_targets_and_slow_for_turns():
    cfg = SpeedAnchors((None, 10.0, 0.0), accel=0.8, brake=1.2)
    arcs = anchor_arcs(_routes(), torch.tensor([12.0]), SPACING, 50, cfg)[0]  # [2 routes, 3 slots, 50]
    assert torch.allclose(arcs[0, 0], 12.0 * torch.arange(1, 51), atol=1e-3)  # straight, current speed kept
    assert torch.allclose(arcs[0, 1, -10:].diff(), torch.full((9,), 10.0), atol=1e-3)  # slowed to 10 m/s
    stop = 12.0 ** 2 / (2 * 1.2)  # braking distance at 1.2 m/s^2
    assert abs(float(arcs[0, 2, -1]) - stop) < 6.0 and bool((arcs[0, 2].diff() >= 0).all())
    assert float(arcs[1, 0, -1]) < float(arcs[0, 0, -1]) - 30.0  # the turning route slows down for its turn
    speeds = torch.cat([arcs[1, 0, :1], arcs[1, 0].diff()])
    turn_step = int((arcs[1, 0] > 200.0).nonzero()[0])
    assert float(speeds[turn_step]) < 6.0  # ~5 m/s through the turn (sqrt(a_lat R))
    standing = anchor_arcs(_routes(), torch.tensor([0.0]), SPACING, 50, cfg)[0]
    assert float(standing[0, 0, -1]) == 0.0 and float(standing[0, 2, -1]) == 0.0  # keep / stop: stays
    assert float(standing[0, 1, -1]) > 350.0  # the taxi slot sets off (0.8 m/s^2 to 10 m/s)

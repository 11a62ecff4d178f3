"""Kinematic speed anchors of the route decoder (model/route_kinematics.py)."""

from __future__ import annotations

import math

import torch

from descent_pyg.core.keys import HOLD_LINE, RUNWAY, TAXIWAY
from descent_pyg.model.route_kinematics import (SpeedAnchors, anchor_arcs, braking_envelope, curvature_speed_cap,
                                               takeoff_points)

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


def _kinds(*runs: tuple) -> torch.Tensor:
    """Point kinds from ``(kind, points)`` runs, ``[1, 2, M]`` (the same kinds on both test routes)."""
    kind = torch.cat([torch.full((n,), k, dtype=torch.long) for k, n in runs])
    return kind.expand(1, 2, -1)


def test_takeoff_points_are_long_runway_runs_only():
    kind = _kinds((TAXIWAY, 10), (RUNWAY, 6), (TAXIWAY, 20), (HOLD_LINE, 2), (RUNWAY, 122))  # a 60 m crossing, a runway
    roll = takeoff_points(kind, SPACING)[0, 0]
    assert not bool(roll[:38].any()) and bool(roll[38:].all())
    assert not bool(takeoff_points(_kinds((TAXIWAY, 131), (RUNWAY, 29)), SPACING).any())  # 29 points of 10 m: < 300 m


def test_takeoff_anchor_rolls_along_a_runway_for_departures_only():
    """A route that turns onto a runway after 200 m: with the take-off anchor the moving slot of a taxiing or
    standing aircraft accelerates along it at 2 m/s^2 towards 75 m/s; the keep-speed slot, a landing (fast, on the
    runway) and an aircraft rolling on the runway already keep the plain profile."""
    plain = SpeedAnchors((None, 10.0))
    roll = SpeedAnchors((None, 10.0), takeoff_mps=75.0, takeoff_accel=2.0)
    onto = _kinds((TAXIWAY, 21), (RUNWAY, 139))
    for v in (6.0, 0.0):
        a = anchor_arcs(_routes(), torch.tensor([v]), SPACING, 50, plain, kind=onto)[0]
        b = anchor_arcs(_routes(), torch.tensor([v]), SPACING, 50, roll, kind=onto)[0]
        assert torch.equal(a[:, 0], b[:, 0])  # keep-speed slot untouched
        on_runway = a[1, 1] > 210.0  # steps once the moving slot is on the runway (plain: at most 10 m/s)
        assert torch.allclose(a[1, 1][~on_runway], b[1, 1][~on_runway])  # the taxi part is the same
        speed = b[1, 1].diff()
        assert float(speed[-1]) > 25.0 and float(speed.diff()[-5:].max()) <= 2.0 + 1e-4  # rolling, at most 2 m/s^2
        assert float(b[1, 1, -1]) > float(a[1, 1, -1]) + 250.0
    runway_now = _kinds((RUNWAY, 160))
    for v in (45.0, 12.0):  # landing roll / already rolling: unchanged
        assert torch.equal(anchor_arcs(_routes(), torch.tensor([v]), SPACING, 50, plain, kind=runway_now),
                           anchor_arcs(_routes(), torch.tensor([v]), SPACING, 50, roll, kind=runway_now))
    lined_up = anchor_arcs(_routes(), torch.tensor([0.0]), SPACING, 50, roll, kind=runway_now)[0, 0, 1]
    assert float(lined_up[-1]) > 1000.0  # standing on the runway: lined up, the roll starts at once
    assert torch.equal(anchor_arcs(_routes(), torch.tensor([6.0]), SPACING, 50, roll),  # no kinds: plain
                       anchor_arcs(_routes(), torch.tensor([6.0]), SPACING, 50, plain))

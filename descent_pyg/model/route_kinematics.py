"""Kinematic speed anchors along candidate routes: how far an aircraft would get along each route.

Taxiing aircraft slow down for turns (a lateral-acceleration limit ``v <= sqrt(a_lat * R)``), brake
ahead of them, and accelerate or brake towards a target speed. The route decoder predicts each
candidate's arc length as such an anchor profile plus a learned residual, so an untrained model already
moves along a turning branch at a plausible speed and the network learns corrections, not the whole
profile. Each route has ``S`` speed slots with their own target: slot 0 keeps the current speed
(``None``), slot ``i`` aims for ``targets_mps[i]`` (e.g. a stop at 0 m/s, or a taxi speed), each under the
route's curvature limit. Longitudinal models of this kind are the usual speed prior of surface
movement (e.g. the curvature-limited profiles of taxi-time prediction); the constants are physical
defaults, not fitted to any data set.

With ``takeoff_mps`` set, the slots with a moving target become take-off rolls where a route runs along a
runway (a run of runway points of at least ``TAKEOFF_STRETCH_M``; a crossing is far shorter): there they
accelerate at ``takeoff_accel`` towards ``takeoff_mps``. This applies to agents that may be about to
depart: slower than ``TAKEOFF_MAX_START_MPS``, and not already on that route's runway unless standing (lined
up). A landing or an aircraft already rolling keeps the plain profile (its keep-speed slot covers it).

Everything here runs without gradient: anchors are a fixed function of the route geometry and the
current speed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import torch

from descent_pyg.core.geometry import wrap_angle_t
from descent_pyg.core.keys import RUNWAY

MAX_GROUND_SPEED_MPS = 100.0  # above any take-off or landing roll; keeps straight pieces' caps finite
TAKEOFF_STRETCH_M = 300.0  # runway points in a run this long are a take-off run (a crossing spans < 100 m)
TAKEOFF_MAX_START_MPS = 30.0  # faster agents are landing or rolling already: no take-off anchor
LINED_UP_MPS = 3.0  # an agent on the runway slower than this may be lined up, waiting to roll


@dataclass(frozen=True)
class SpeedAnchors:
    """Settings of the anchor profiles (m, s).

    Attributes:
        targets_mps: Target speed per slot (``None``: the current speed); its length is the slot count ``S``.
        lat_accel: Lateral-acceleration limit in turns (m/s²).
        accel: Longitudinal acceleration towards a higher target (m/s²).
        brake: Braking towards a lower target or a turn ahead (m/s², positive).
        min_turn_speed: Floor of the curvature limit (m/s).
        window_m: Half-width of the arc window over which the heading change gives the curvature (m).
        takeoff_mps: Target of the moving slots along a runway for an agent that may depart (``None``: off).
        takeoff_accel: Their acceleration there (m/s²).
    """

    targets_mps: Sequence[Optional[float]]
    lat_accel: float = 1.0
    accel: float = 0.8
    brake: float = 1.2
    min_turn_speed: float = 2.0
    window_m: float = 20.0
    takeoff_mps: Optional[float] = None
    takeoff_accel: float = 2.0


def curvature_speed_cap(pts: torch.Tensor, spacing_m: float, lat_accel: float, window_m: float,
                        v_min: float, v_max: float = MAX_GROUND_SPEED_MPS) -> torch.Tensor:
    """Curvature speed limit ``sqrt(lat_accel / kappa)`` at every route point (m/s, within ``[v_min, v_max]``),
    ``kappa`` from the unwrapped heading change over ``± window_m`` of arc.

    Shapes:
        pts ``[..., M, 2]`` (points ``spacing_m`` apart) -> ``[..., M]``.
    """
    d = pts[..., 1:, :] - pts[..., :-1, :]  # [..., M-1, 2]
    heading = torch.atan2(d[..., 1], d[..., 0])
    turn = wrap_angle_t(heading[..., 1:] - heading[..., :-1])  # [..., M-2]
    unwrapped = torch.cat([torch.zeros_like(heading[..., :1]), turn.cumsum(-1)], -1)  # [..., M-1] per piece
    unwrapped = torch.cat([unwrapped, unwrapped[..., -1:]], -1)  # [..., M]: point i -> the piece leaving it
    m = unwrapped.shape[-1]
    w = max(1, round(window_m / spacing_m))
    idx = torch.arange(m, device=pts.device)
    lo, hi = (idx - w).clamp(0, m - 1), (idx + w).clamp(0, m - 1)
    span = ((hi - lo).to(pts.dtype) * spacing_m).clamp_min(spacing_m)
    kappa = (unwrapped[..., hi] - unwrapped[..., lo]).abs() / span
    return (lat_accel / kappa.clamp_min(1e-9)).sqrt().clamp(v_min, max(v_min, v_max))


def braking_envelope(cap: torch.Tensor, spacing_m: float, brake: float) -> torch.Tensor:
    """Highest speed at each point from which every later cap can still be met braking at ``brake``:
    ``env_i^2 = min_{j >= i} (cap_j^2 + 2 brake (s_j - s_i))``, a reversed running minimum.

    Shapes:
        cap ``[..., M]`` -> ``[..., M]``.
    """
    arc = torch.arange(cap.shape[-1], device=cap.device, dtype=cap.dtype) * spacing_m
    budget = cap.square() + 2.0 * brake * arc  # [..., M]
    ahead = budget.flip(-1).cummin(-1).values.flip(-1)
    return (ahead - 2.0 * brake * arc).clamp_min(0.0).sqrt()


def takeoff_points(kind: torch.Tensor, spacing_m: float, stretch_m: float = TAKEOFF_STRETCH_M) -> torch.Tensor:
    """Route points inside a run of consecutive runway points at least ``stretch_m`` long.

    Shapes:
        kind ``[..., M]`` (route point kinds) -> ``[..., M]`` bool.
    """
    rwy = kind == RUNWAY
    start = rwy & ~torch.cat([torch.zeros_like(rwy[..., :1]), rwy[..., :-1]], -1)
    run = start.long().cumsum(-1) * rwy  # [..., M]: 1-based index of the runway run, 0 off runway
    count = torch.zeros(*run.shape[:-1], run.shape[-1] + 1, dtype=torch.long, device=kind.device)
    count.scatter_add_(-1, run, torch.ones_like(run))
    return rwy & (count.gather(-1, run) * spacing_m >= stretch_m)


def may_take_off(kind: torch.Tensor, speed: torch.Tensor) -> torch.Tensor:
    """Whether the take-off anchor applies per route: slower than ``TAKEOFF_MAX_START_MPS`` and not on a runway
    at the route's start unless slower than ``LINED_UP_MPS``.

    Shapes:
        kind ``[B, R, M]``, speed ``[B]`` -> ``[B, R]`` bool.
    """
    v = speed.view(-1, 1)
    return (v < TAKEOFF_MAX_START_MPS) & ((kind[..., 0] != RUNWAY) | (v < LINED_UP_MPS))


def _at_arc(profile: torch.Tensor, arc: torch.Tensor, spacing_m: float) -> torch.Tensor:
    """Linear interpolation of ``profile [..., M]`` at one arc length per row, ``arc [...]`` (clamped to the
    route). ``-> [...]``."""
    m = profile.shape[-1]
    idx = (arc / spacing_m).clamp(0, m - 1).unsqueeze(-1)
    i0 = idx.floor().clamp(max=m - 2).long()
    frac = idx - i0.to(idx.dtype)
    p0, p1 = profile.gather(-1, i0), profile.gather(-1, i0 + 1)
    return (p0 + frac * (p1 - p0)).squeeze(-1)


@torch.no_grad()
def anchor_arcs(pts: torch.Tensor, speed: torch.Tensor, spacing_m: float, fut_len: int, cfg: SpeedAnchors,
                dt: float = 1.0, kind: Optional[torch.Tensor] = None) -> torch.Tensor:
    """Arc length (m) reached at every future step along every route, per speed slot.

    Each slot starts at the current speed and moves towards its target speed (at most ``cfg.accel`` up,
    ``cfg.brake`` down per second), never above the route's braking envelope of its curvature limits;
    speeds stay non-negative (a reversing agent is left to the learned residual). With ``cfg.takeoff_mps``
    and the route point kinds, the moving slots of the routes :func:`may_take_off` allows aim for
    ``cfg.takeoff_mps`` at ``cfg.takeoff_accel`` on :func:`takeoff_points`.

    Shapes:
        pts ``[B, R, M, 2]``, speed ``[B]`` (m/s), kind ``[B, R, M]`` -> ``[B, R, S, F]``.
    """
    b, r = pts.shape[:2]
    s_slots = len(cfg.targets_mps)
    cap = curvature_speed_cap(pts, spacing_m, cfg.lat_accel, cfg.window_m, cfg.min_turn_speed)
    env = braking_envelope(cap, spacing_m, cfg.brake).unsqueeze(2).expand(b, r, s_slots, -1)  # [B, R, S, M]
    v0 = speed.clamp_min(0.0).view(b, 1, 1).expand(b, r, s_slots)
    fixed = torch.tensor([float("nan") if t is None else float(t) for t in cfg.targets_mps], dtype=pts.dtype,
                         device=pts.device)
    target = torch.where(torch.isnan(fixed), v0, fixed.expand_as(v0))  # [B, R, S]
    roll = None  # [B, R, S, M] float: 1 where a slot's profile is a take-off roll
    if cfg.takeoff_mps is not None and kind is not None:
        moving = torch.nan_to_num(fixed, nan=0.0) > 0  # [S]: slots with a moving target
        roll = (takeoff_points(kind, spacing_m) & may_take_off(kind, speed)[..., None])[:, :, None, :] & moving[:, None]
        roll = roll.to(pts.dtype)
    v, arc = v0.clone(), torch.zeros_like(v0)
    out = []
    for _ in range(fut_len):
        goal, accel = target, torch.full_like(target, cfg.accel)
        if roll is not None:
            rolling = _at_arc(roll, arc, spacing_m) > 0.5  # [B, R, S]
            goal = torch.where(rolling, torch.full_like(target, cfg.takeoff_mps), goal)
            accel = torch.where(rolling, torch.full_like(target, cfg.takeoff_accel), accel)
        goal = torch.minimum(goal, _at_arc(env, arc, spacing_m))
        v_next = (v + torch.minimum((goal - v).clamp(min=-cfg.brake * dt), accel * dt)).clamp_min(0.0)
        arc = arc + 0.5 * (v + v_next) * dt
        v = v_next
        out.append(arc)
    return torch.stack(out, -1)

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

Everything here runs without gradient: anchors are a fixed function of the route geometry and the
current speed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import torch

from descent_pyg.core.geometry_t import wrap_angle_t

MAX_GROUND_SPEED_MPS = 100.0  # above any take-off or landing roll; keeps straight pieces' caps finite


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
    """

    targets_mps: Sequence[Optional[float]]
    lat_accel: float = 1.0
    accel: float = 0.8
    brake: float = 1.2
    min_turn_speed: float = 2.0
    window_m: float = 20.0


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
                dt: float = 1.0) -> torch.Tensor:
    """Arc length (m) reached at every future step along every route, per speed slot.

    Each slot starts at the current speed and moves towards its target speed (at most ``cfg.accel`` up,
    ``cfg.brake`` down per second), never above the route's braking envelope of its curvature limits;
    speeds stay non-negative (a reversing agent is left to the learned residual).

    Shapes:
        pts ``[B, R, M, 2]``, speed ``[B]`` (m/s) -> ``[B, R, S, F]``.
    """
    b, r = pts.shape[:2]
    s_slots = len(cfg.targets_mps)
    cap = curvature_speed_cap(pts, spacing_m, cfg.lat_accel, cfg.window_m, cfg.min_turn_speed)
    env = braking_envelope(cap, spacing_m, cfg.brake).unsqueeze(2).expand(b, r, s_slots, -1)  # [B, R, S, M]
    v0 = speed.clamp_min(0.0).view(b, 1, 1).expand(b, r, s_slots)
    fixed = torch.tensor([float("nan") if t is None else float(t) for t in cfg.targets_mps], dtype=pts.dtype,
                         device=pts.device)
    target = torch.where(torch.isnan(fixed), v0, fixed.expand_as(v0))  # [B, R, S]
    v, arc = v0.clone(), torch.zeros_like(v0)
    out = []
    for _ in range(fut_len):
        goal = torch.minimum(target, _at_arc(env, arc, spacing_m))
        v_next = (v + (goal - v).clamp(-cfg.brake * dt, cfg.accel * dt)).clamp_min(0.0)
        arc = arc + 0.5 * (v + v_next) * dt
        v = v_next
        out.append(arc)
    return torch.stack(out, -1)

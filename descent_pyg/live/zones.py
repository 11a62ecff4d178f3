"""Conflict geometry shared by the alerts (on predicted modes) and the true events (on recorded tracks).

Runway zones come from the airfield's runway lines, whose ends include AmeliaMaps' 1609 m extensions;
the paved runway is the middle part, by the simulator's rule (:mod:`descent_pyg.sim.world`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import List

import numpy as np

from descent_pyg.core import keys as K
from descent_pyg.live.config import LiveConfig
from descent_pyg.maps.airfield import Airfield
from descent_pyg.sim.params import EXTENSION_M
from descent_pyg.sim.world import MIN_PAVED_M


@dataclass
class RunwayZones:
    """Runway axes. Shapes: ``origin [R, 2]``, ``axis [R, 2]`` unit vectors, ``paved [R, 2]`` arc positions."""

    names: List[str]
    origin: np.ndarray
    axis: np.ndarray
    paved: np.ndarray

    @classmethod
    def from_airfield(cls, af: Airfield) -> "RunwayZones":
        names, origin, axis, paved = [], [], [], []
        for rw in af.runways:
            a, b = np.asarray(rw.end_a, dtype=np.float64), np.asarray(rw.end_b, dtype=np.float64)
            length = float(np.linalg.norm(b - a))
            ext = EXTENSION_M if length - 2 * EXTENSION_M >= MIN_PAVED_M else 0.25 * length
            names.append(rw.name)
            origin.append(a)
            axis.append((b - a) / max(length, 1e-9))
            paved.append((ext, length - ext))
        return cls(names, np.array(origin).reshape(-1, 2), np.array(axis).reshape(-1, 2), np.array(paved).reshape(-1, 2))

    def __len__(self) -> int:
        return len(self.names)


def occupancy(points: np.ndarray, zones: RunwayZones, cfg: LiveConfig) -> np.ndarray:
    """Which runway each point occupies (strip, or short final moving towards the runway).

    Velocities are the differences of consecutive points (1 s apart); the first point uses the next one's.

    Shapes:
        points ``[..., T, 2]`` (T >= 2) -> ``[..., R, T]`` bool.
    """
    d = np.diff(points, axis=-2)
    vel = np.concatenate([d[..., :1, :], d], axis=-2)  # [..., T, 2]
    rel = points[..., None, :, :] - zones.origin[:, None, :]  # [..., R, T, 2]
    u = zones.axis[:, None, :]
    along = (rel * u).sum(-1)
    cross = np.abs(rel[..., 0] * u[..., 1] - rel[..., 1] * u[..., 0])
    v_along = (vel[..., None, :, :] * u).sum(-1)
    lo, hi = zones.paved[:, 0, None], zones.paved[:, 1, None]
    strip = (along >= lo) & (along <= hi) & (cross <= cfg.runway_half_width_m)
    near = cross <= cfg.final_half_width_m
    final_a = near & (along < lo) & (along >= lo - cfg.final_zone_m) & (v_along > cfg.final_min_speed_mps)
    final_b = near & (along > hi) & (along <= hi + cfg.final_zone_m) & (v_along < -cfg.final_min_speed_mps)
    return strip | final_a | final_b


def separation_minima(type_codes: np.ndarray, cfg: LiveConfig) -> np.ndarray:
    """Pairwise separation minimum (m) by agent class. Shapes: ``[N]`` Amelia Type codes -> ``[N, N]``."""
    aircraft = np.array([K.AMELIA_TYPE_TO_CLASS.get(int(c), K.GROUND_VEHICLE) == K.AIRCRAFT for c in type_codes], dtype=bool)
    both = aircraft[:, None] & aircraft[None, :]
    neither = ~aircraft[:, None] & ~aircraft[None, :]
    return np.where(both, cfg.sep_aircraft_m, np.where(neither, cfg.sep_vehicle_m, cfg.sep_mixed_m))

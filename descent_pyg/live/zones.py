"""Conflict geometry shared by the alerts (on predicted modes) and the true events (on recorded tracks).

The runway geometry itself (paved strips, short finals, use through crossing runways) is
:mod:`descent_pyg.maps.runway_zones`; here it takes its settings from ``LiveConfig``. Separation minima by
agent class are live settings too (:func:`separation_minima`).
"""

from __future__ import annotations

from typing import Tuple

import numpy as np

from descent_pyg.core import keys as K
from descent_pyg.live.config import LiveConfig
from descent_pyg.maps import runway_zones
from descent_pyg.maps.runway_zones import RunwayZones, ZoneGeometry

__all__ = ["RunwayZones", "occupancy", "runway_use", "separation_minima", "zone_geometry"]


def zone_geometry(cfg: LiveConfig) -> ZoneGeometry:
    """The runway-zone settings of a live configuration."""
    return ZoneGeometry(cfg.runway_half_width_m, cfg.final_zone_m, cfg.final_half_width_m, cfg.final_min_speed_mps)


def occupancy(points: np.ndarray, zones: RunwayZones, cfg: LiveConfig) -> np.ndarray:
    """:func:`descent_pyg.maps.runway_zones.occupancy` with ``cfg``'s zones. ``[..., T, 2]`` -> ``[..., R, T]`` bool."""
    return runway_zones.occupancy(points, zones, zone_geometry(cfg))


def runway_use(points: np.ndarray, zones: RunwayZones, cfg: LiveConfig) -> Tuple[np.ndarray, np.ndarray]:
    """:func:`descent_pyg.maps.runway_zones.runway_use` with ``cfg``'s zones. ``[..., T, 2]`` -> two ``[..., R, T]``."""
    return runway_zones.runway_use(points, zones, zone_geometry(cfg))


def separation_minima(type_codes: np.ndarray, cfg: LiveConfig) -> np.ndarray:
    """Pairwise separation minimum (m) by agent class. Shapes: ``[N]`` Amelia Type codes -> ``[N, N]``."""
    aircraft = np.array([K.AMELIA_TYPE_TO_CLASS.get(int(c), K.GROUND_VEHICLE) == K.AIRCRAFT for c in type_codes], dtype=bool)
    both = aircraft[:, None] & aircraft[None, :]
    neither = ~aircraft[:, None] & ~aircraft[None, :]
    return np.where(both, cfg.sep_aircraft_m, np.where(neither, cfg.sep_vehicle_m, cfg.sep_mixed_m))

"""Conflict geometry shared by the alerts (on predicted modes) and the true events (on recorded tracks).

The runway geometry itself (paved strips, short finals, use at the intersections of crossing runways) is
:mod:`descent_pyg.maps.runway_zones`; here it takes its settings from ``LiveConfig``. Separation minima by
agent class are live settings too (:func:`separation_minima`).

Two agents on one runway are not in conflict once one of them has passed the other and runs away from it
(:func:`left_behind`): a crossing or a line-up behind a departure that has rolled past the crossing point, or
behind a landing that has passed it, or a landing 6,000 ft behind a departure, is what ATC clears and what
runway status lights allow (a runway entrance light goes off once the fast traffic has passed its intersection).
The simulator allows it too: a departure keeps its runway's lock only until it is airborne.
"""

from __future__ import annotations

from typing import Tuple

import numpy as np

from descent_pyg.core import keys as K
from descent_pyg.live.config import LiveConfig
from descent_pyg.maps import runway_zones
from descent_pyg.maps.runway_zones import RunwayZones, ZoneGeometry, axis_coords, crossing_stretch, uses

# An agent moving along the runway at this share of the speed of one ahead of it follows it down the runway.
CHASE_SHARE = 0.5
# A follower this far behind, not catching up, is separated on the same runway: FAA JO 7110.65 3-9-6 / 3-10-3 let a
# departure roll, or an arrival cross the threshold, once the departure ahead is airborne and 6,000 ft (1,829 m,
# category III aircraft) down the runway, as the simulator's runway locks do (a departure holds its lock until
# airborne).
SAME_RUNWAY_SEPARATION_M = 1829.0

__all__ = ["RunwayZones", "axis_coords", "apart_on_runway", "crossing_stretch", "left_behind", "occupancy", "runway_use",
           "separation_minima", "uses", "zone_geometry"]


def zone_geometry(cfg: LiveConfig) -> ZoneGeometry:
    """The runway-zone settings of a live configuration."""
    return ZoneGeometry(cfg.runway_half_width_m, cfg.final_zone_m, cfg.final_half_width_m, cfg.final_min_speed_mps)


def occupancy(points: np.ndarray, zones: RunwayZones, cfg: LiveConfig) -> np.ndarray:
    """:func:`descent_pyg.maps.runway_zones.occupancy` with ``cfg``'s zones. ``[..., T, 2]`` -> ``[..., R, T]`` bool."""
    return runway_zones.occupancy(points, zones, zone_geometry(cfg))


def runway_use(points: np.ndarray, zones: RunwayZones, cfg: LiveConfig) -> Tuple[np.ndarray, np.ndarray]:
    """:func:`descent_pyg.maps.runway_zones.runway_use` with ``cfg``'s zones.

    Shapes: ``[..., T, 2]`` -> occupied ``[..., R, T]``, via ``[..., R, R, T]``.
    """
    return runway_zones.runway_use(points, zones, zone_geometry(cfg))


def separation_minima(type_codes: np.ndarray, cfg: LiveConfig) -> np.ndarray:
    """Pairwise separation minimum (m) by agent class. Shapes: ``[N]`` Amelia Type codes -> ``[N, N]``."""
    aircraft = np.array([K.AMELIA_TYPE_TO_CLASS.get(int(c), K.GROUND_VEHICLE) == K.AIRCRAFT for c in type_codes], dtype=bool)
    both = aircraft[:, None] & aircraft[None, :]
    neither = ~aircraft[:, None] & ~aircraft[None, :]
    return np.where(both, cfg.sep_aircraft_m, np.where(neither, cfg.sep_vehicle_m, cfg.sep_mixed_m))


def left_behind(along_a: np.ndarray, v_a: np.ndarray, along_b: np.ndarray, v_b: np.ndarray, cfg: LiveConfig) -> np.ndarray:
    """Has agent ``b`` passed agent ``a`` on a runway and does it run away from it?

    ``b`` moves along the runway at ``moving_mps`` or more, lies more than ``runway_half_width_m`` ahead of ``a``
    in its direction of travel, and ``a`` does not follow it down the runway (``a``'s speed in ``b``'s direction
    is below ``CHASE_SHARE`` of ``b``'s: a crossing at an angle moves a few m/s along the runway, a second
    take-off roll as fast as the first) or follows it ``SAME_RUNWAY_SEPARATION_M`` or more behind without
    catching up (a landing or a take-off behind a departure that is 6,000 ft down the runway). Arc positions and
    speeds along the same runway axis (:func:`~descent_pyg.maps.runway_zones.axis_coords`); any broadcastable
    shapes; NaN gives False.
    """
    way = np.sign(v_b)
    speed_b = np.abs(v_b)
    with np.errstate(invalid="ignore"):
        ahead = (along_b - along_a) * way
        follows = v_a * way >= CHASE_SHARE * speed_b
        separated = (ahead >= SAME_RUNWAY_SEPARATION_M) & (v_a * way <= speed_b)
        return (speed_b >= cfg.moving_mps) & (ahead > cfg.runway_half_width_m) & (~follows | separated)


def apart_on_runway(along_a: np.ndarray, v_a: np.ndarray, along_b: np.ndarray, v_b: np.ndarray,
                    cfg: LiveConfig) -> np.ndarray:
    """Either agent has left the other behind (:func:`left_behind`, both ways round): no runway conflict."""
    return left_behind(along_a, v_a, along_b, v_b, cfg) | left_behind(along_b, v_b, along_a, v_a, cfg)

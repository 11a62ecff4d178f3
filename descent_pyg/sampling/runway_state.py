"""Which runways are in use now, and where a candidate route runs onto one of them.

An aircraft holding short of a runway waits while the runway is in use (a take-off roll, a landing, a crossing,
an arrival on short final) and enters when it is free; surface safety logic such as the FAA's Runway Status
Lights switches its entrance lights on the same state. The scene graph holds the other agents, but the route
decoder builds each route's token from the route's own points, so nothing tells it that the runway a route
enters is in use. :func:`runway_state` derives that state from the other agents' last two positions (no future
information), with the geometry the live alerts and the true events use (:mod:`descent_pyg.maps.runway_zones`:
paved strip, short final, use through a crossing runway), and :func:`route_runway_state` gives every route point
on a runway that runway's state, as extra per-point channels of the route tokens (``routes.runway_state``).

Channels (``RUNWAY_STATE_CHANNELS``): in use by another agent (0 / 1), occupied by another agent (0 / 1; in use
but not occupied means a roll or landing on a crossing runway that will run through it), and the fastest such
agent's speed over ``SPEED_SCALE_MPS`` (a landing at 60 m/s clears an intersection sooner, and is another hazard,
than a crossing at 5 m/s).
"""

from __future__ import annotations

from typing import Any, Dict, Tuple

import numpy as np

from descent_pyg.core.geometry import to_world
from descent_pyg.core.keys import RUNWAY_STATE_CHANNELS as CHANNELS
from descent_pyg.maps.airfield import Airfield
from descent_pyg.maps.runway_zones import RunwayZones, ZoneGeometry, runway_use
from descent_pyg.sampling.index import per_table

SPEED_SCALE_MPS = 50.0  # speed scale of the fastest-user channel (a landing roll starts near 60-70 m/s)
GEOMETRY = ZoneGeometry()  # the live alerts' default zones
_ZONES: Dict[int, Tuple[Any, RunwayZones]] = {}


def airfield_zones(af: Airfield) -> RunwayZones:
    """The runway zones of ``af`` (built once per segment table); runway ``k`` is segment ``runway_id`` ``k``."""
    return per_table(_ZONES, af.segments, lambda _t: RunwayZones.from_airfield(af))


def last_positions(hist: np.ndarray, hist_mask: np.ndarray, pos: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """Every agent's last two history positions in the world frame (the last one twice where the one before is
    missing: standing).

    Shapes:
        hist ``[A, H, >=2]`` (x, y in each agent's frame), hist_mask ``[A, H]``, pos ``[A, 2]``, yaw ``[A]`` ->
        ``[A, 2, 2]``.
    """
    last = np.asarray(hist[:, -2:, :2], dtype=np.float64).copy()  # [A, 2, 2]
    last[~np.asarray(hist_mask[:, -2], dtype=bool), 0] = last[~np.asarray(hist_mask[:, -2], dtype=bool), 1]
    return to_world(last, np.asarray(pos, dtype=np.float64), np.asarray(yaw, dtype=np.float64))


def runway_state(zones: RunwayZones, last: np.ndarray, speed_mps: np.ndarray, valid: np.ndarray, exclude: int,
                 geometry: ZoneGeometry = GEOMETRY) -> np.ndarray:
    """The state of every runway from the agents present now, without agent ``exclude`` (the focal agent).

    Args:
        zones: The airfield's runway zones.
        last: Each agent's last two positions, world frame (m), 1 s apart (:func:`last_positions`).
        speed_mps: Current speeds (m/s).
        valid: Agents with a position at the current step.
        exclude: Agent row left out.
        geometry: Strip and final-approach widths.

    Returns:
        ``[R, CHANNELS]`` float32: in use, occupied, fastest user's speed / ``SPEED_SCALE_MPS``.

    Shapes:
        last ``[A, 2, 2]``, speed_mps / valid ``[A]``.
    """
    state = np.zeros((len(zones), CHANNELS), dtype=np.float32)
    keep = np.asarray(valid, dtype=bool).copy()
    if 0 <= exclude < len(keep):
        keep[exclude] = False
    if not keep.any() or len(zones) == 0:
        return state
    occupied, used = runway_use(last[keep], zones, geometry)  # [A', R, 2]
    occupied, used = occupied[..., -1], used[..., -1]  # [A', R] now
    speed = np.abs(np.asarray(speed_mps, dtype=np.float64)[keep])[:, None] / SPEED_SCALE_MPS  # [A', 1]
    state[:, 0] = used.any(0)
    state[:, 1] = occupied.any(0)
    state[:, 2] = np.where(used, speed, 0.0).max(0)
    return state


def route_runway_state(runways: np.ndarray, state: np.ndarray) -> np.ndarray:
    """Each route point's runway state: the channels of the runway under it, zeros off runways.

    Shapes:
        runways ``[C, M]`` int (-1: no runway), state ``[R, CHANNELS]`` -> ``[C, M, CHANNELS]`` float32.
    """
    runways = np.asarray(runways, dtype=np.int64)
    padded = np.concatenate([state.astype(np.float32), np.zeros((1, state.shape[1]), np.float32)])
    return padded[np.where(runways >= 0, runways, len(state))]

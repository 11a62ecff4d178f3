"""Which runways are in use now, and where a candidate route runs onto one of them.

An aircraft holding short of a runway waits while the runway is in use (a take-off roll, a landing, a crossing,
an arrival on short final) and enters when it is free; surface safety logic such as the FAA's Runway Status
Lights switches its entrance lights on the same state ("a target on the runway or an arrival on final"). The
scene graph holds the other agents, but the route decoder scores each route from its own points, so it cannot
see that the runway its route enters is occupied. :func:`runway_occupancy` derives that state from the agents'
current positions only (no future information), and :func:`route_runway_state` marks every route point that
lies on a runway with it, as extra per-point channels of the route tokens (``routes.runway_state``).

A runway counts as occupied by an agent whose current segment (the association of
:mod:`descent_pyg.sampling.association`) belongs to it and who is within ``ON_RUNWAY_M`` of that segment's
centreline. The runway lines include AmeliaMaps' 1609 m extensions past both ends, so an arrival within about
one nautical mile of the threshold occupies the runway it is landing on. The channels are the occupancy
(0 / 1) and the fastest occupant's speed over ``SPEED_SCALE_MPS``, since a landing at 60 m/s clears the
intersection sooner and is a different hazard than a crossing at 5 m/s.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from descent_pyg.core.geometry import piece_distance
from descent_pyg.core.keys import RUNWAY_STATE_CHANNELS as CHANNELS

ON_RUNWAY_M = 40.0  # lateral distance from a runway centreline that counts as on it (hold lines lie ~75-90 m off)
SPEED_SCALE_MPS = 50.0  # speed scale of the occupant-speed channel (a landing roll starts near 60-70 m/s)


def runway_occupancy(table: Any, cur: np.ndarray, pos: np.ndarray, speed_mps: np.ndarray, valid: np.ndarray,
                     exclude: int) -> np.ndarray:
    """The state of every runway from the agents present now, without agent ``exclude`` (the focal agent).

    Args:
        table: The airfield's segment table (``points``, ``runway_id``).
        cur: Current segment of each agent.
        pos: Agent positions (m, internal frame).
        speed_mps: Current speeds (m/s).
        valid: Agents with a position at the current step.
        exclude: Agent row left out.

    Returns:
        ``[num_runways, CHANNELS]`` float32: occupied (0 / 1) and the fastest occupant's speed / ``SPEED_SCALE_MPS``.

    Shapes:
        cur / speed_mps / valid ``[A]``, pos ``[A, 2]``.
    """
    runway_id = np.asarray(table.runway_id, dtype=np.int64)
    state = np.zeros((int(runway_id.max(initial=-1)) + 1, CHANNELS), dtype=np.float32)
    cur = np.asarray(cur, dtype=np.int64)
    rid = runway_id[cur]  # [A]
    cand = np.flatnonzero((rid >= 0) & np.asarray(valid, dtype=bool) & (np.arange(len(cur)) != exclude))
    if len(cand) == 0:
        return state
    seg = np.asarray(table.points, dtype=np.float64)[cur[cand]]  # [A', P, 2]
    vec = seg[:, 1:] - seg[:, :-1]
    norm2 = np.maximum(vec[..., 0] ** 2 + vec[..., 1] ** 2, 1e-12)
    dist = piece_distance(np.asarray(pos, dtype=np.float64)[cand, None], seg[:, :-1], vec, norm2).min(-1)  # [A']
    on = cand[dist <= ON_RUNWAY_M]
    for r, v in zip(rid[on], np.abs(np.asarray(speed_mps, dtype=np.float64)[on])):
        state[r, 0] = 1.0
        state[r, 1] = max(state[r, 1], float(v) / SPEED_SCALE_MPS)
    return state


def route_runway_state(runways: np.ndarray, occupancy: np.ndarray) -> np.ndarray:
    """Each route point's runway state: the occupancy channels of the runway under it, zeros off runways.

    Shapes:
        runways ``[C, M]`` int (-1: no runway), occupancy ``[num_runways, CHANNELS]`` -> ``[C, M, CHANNELS]`` float32.
    """
    runways = np.asarray(runways, dtype=np.int64)
    padded = np.concatenate([occupancy.astype(np.float32), np.zeros((1, occupancy.shape[1]), np.float32)])
    return padded[np.where(runways >= 0, runways, len(occupancy))]

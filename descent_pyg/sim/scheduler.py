"""Traffic demand and runway configuration per airport and hour.

Wind: a per-day random direction that drifts each hour and sometimes shifts by 90–180°. The active
configuration takes arrivals and departures into the wind: each (runway, direction) of a runway at
least ``USABLE_LENGTH_SHARE`` of the longest scores its
headwind component plus a small bonus for paved length; arrivals use the best, departures the best
other runway with at least ``MIN_HEADWIND`` (or, in a crosswind, as much headwind as the arrivals get),
preferring one that does not cross the arrival runway, otherwise the same runway.
Demand per hour: Poisson arrivals and departures (half the airport's movement rate each), ground
vehicle trips, and long-parked aircraft at stands.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import List, Tuple

import numpy as np

from descent_pyg.sim.params import TRAFFIC, SimParams
from descent_pyg.sim.world import World

WIND_DRIFT_DEG = 15.0
WIND_SHIFT_P = 0.12
MIN_HEADWIND = 0.3
LENGTH_BONUS = 0.3
# Airliner operations use runways at least this share of the longest paved length (a take-off roll to
# 85 m/s at 1.8 m/s² needs about 2 km; KBOS 14/32 at 1.5 km is a light-aircraft runway).
USABLE_LENGTH_SHARE = 0.65


@dataclass(frozen=True)
class RunwayConfig:
    """Active runways of one hour: ``(runway index, forward)`` for arrivals and departures."""

    wind_from_deg: float
    arrival: Tuple[int, bool]
    departure: Tuple[int, bool]


@dataclass(frozen=True)
class Event:
    """Something that starts at second ``t`` (relative to the first simulated hour).

    ``kind`` is ``arrival``, ``departure``, ``vehicle`` or ``parked``; ``lead``/``dwell`` are the
    visible time before a departure's pushback and after an arrival/vehicle trip ends, or the whole
    visible span of a parked aircraft; ``type_code`` the reported Amelia Type.
    """

    t: int
    kind: str
    lead: float
    dwell: float
    type_code: int


def wind_series(rng: np.random.Generator, hours: int) -> List[float]:
    """Wind-from direction (deg) for each simulated hour (index 0 is the warm-up hour)."""
    w = float(rng.uniform(0.0, 360.0))
    out = []
    for _ in range(hours):
        out.append(w % 360.0)
        w += rng.normal(0.0, WIND_DRIFT_DEG)
        if rng.random() < WIND_SHIFT_P:
            w += rng.choice([-1.0, 1.0]) * rng.uniform(90.0, 180.0)
    return out


def choose_config(world: World, wind_from_deg: float) -> RunwayConfig:
    """Runway configuration for one wind direction."""
    if not world.runways:
        raise ValueError(f"{world.af.airport.icao}: no runways")
    longest = max(rw.paved[1] - rw.paved[0] for rw in world.runways)
    cands = []
    for rw in world.runways:
        if rw.paved[1] - rw.paved[0] < USABLE_LENGTH_SHARE * longest:
            continue
        for fwd in (True, False):
            d = rw.direction if fwd else -rw.direction
            head = math.cos(math.radians(wind_from_deg) - math.atan2(d[1], d[0]))
            cands.append((head + LENGTH_BONUS * (rw.paved[1] - rw.paved[0]) / longest, head, rw.index, fwd))
    cands.sort(key=lambda c: (-c[0], c[2], not c[3]))
    arr = cands[0]
    floor = min(MIN_HEADWIND, arr[1]) - 1e-9  # in a crosswind, any runway as much into the wind as the arrivals'
    others = [c for c in cands if c[2] != arr[2] and c[1] >= floor]
    others.sort(key=lambda c: (bool(world.touching[c[2], arr[2]]), world.runways[c[2]].group == world.runways[arr[2]].group))
    dep = others[0] if others else arr
    return RunwayConfig(wind_from_deg, (arr[2], arr[3]), (dep[2], dep[3]))


def hour_events(icao: str, rng: np.random.Generator, params: SimParams, t0: int, n_stands: int) -> List[Event]:
    """Demand of one hour starting at second ``t0``, sorted by time."""
    lvl = TRAFFIC[icao]
    ev: List[Event] = []
    unknown = lambda: 2 if rng.random() < lvl.unknown_share else None  # noqa: E731
    for kind in ("arrival", "departure"):
        for t in rng.uniform(0, 3600, rng.poisson(lvl.movements / 2.0)):
            code = unknown() or 0
            ev.append(Event(t0 + int(t), kind, params.draw(rng, "departure_lead"), params.draw(rng, "arrival_dwell"), code))
    for t in rng.uniform(0, 3600, rng.poisson(lvl.vehicles)):
        ev.append(Event(t0 + int(t), "vehicle", 0.0, params.draw(rng, "vehicle_dwell"), unknown() or 1))
    for t in rng.uniform(0, 3600, rng.poisson(lvl.parked_share * n_stands / 4.0)):
        ev.append(Event(t0 + int(t), "parked", 0.0, params.draw(rng, "parked_dwell"), unknown() or 0))
    ev.sort(key=lambda e: (e.t, e.kind))
    return ev


def initial_parked(icao: str, rng: np.random.Generator, params: SimParams, t0: int, n_stands: int) -> List[Event]:
    """Aircraft already parked (transponder on) when the simulation starts."""
    n = int(round(TRAFFIC[icao].parked_share * n_stands))
    return [Event(t0, "parked", 0.0, params.draw(rng, "parked_dwell"), 2 if rng.random() < TRAFFIC[icao].unknown_share else 0) for _ in range(n)]

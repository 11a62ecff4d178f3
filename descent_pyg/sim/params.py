"""Behaviour constants of the surface-traffic simulator (named once) and deterministic RNG streams.

All distances are metres, speeds m/s, accelerations m/s², times seconds, altitudes metres inside the
simulator (converted to feet/knots only by the writer). Ranges ``(lo, hi)`` are sampled uniformly per
agent.

Calibration (``descent simulate --airport all --hours 1 --seed 0 --calibrate``): the values
below were tuned so that departures are not starved at the busy airports (takeoffs per hour track the
departure demand) and the mean 50 s path of a full-window agent lands near the 300-900 m band:

- runway slots (:mod:`descent_pyg.sim.locks`): every runway user books a per-runway window; the hold
  times before booking are short (``hold_wait_dep`` 0-10 s, ``hold_wait_cross`` 0-5 s, ``lineup_wait``
  3-12 s, the drawn value booked) because the slot itself provides the spacing; ``arrival_lock_lead_s``
  20 s: the landing runway must be free 20 s (about 1400 m) before touchdown, and a go-around follows
  when it still is not about 8 s out (``GO_AROUND_M``); routes pay ``world.CROSSING_COST_M`` per runway
  entry/exit, so they cross fewer runways;
- taxi: ``taxi_speed`` 9-15 m/s on straights (issue: 8-15 m/s), curvature-limited at ``lat_accel``,
  accelerating at 0.6-1.0 m/s²; ``stop_prob`` 0.1 random stops of 5-30 s;
- stands (all inside the geofence, see :meth:`World._find_stands`): a departure is visible
  ``departure_lead`` 10-120 s before pushback (transponder switched on shortly before pushback);
  arrivals stay visible ``arrival_dwell`` 10-90 s after parking; long-parked aircraft that keep
  broadcasting (``parked_dwell`` 10-90 min) occupy ``TRAFFIC.parked_share`` = 2-7 % of the stands
  (more at the small fields with few movers, less where they would dominate the stationary share);
- ground vehicles (Type 1): 13.5-36 trips per hour of 0.6-3 km, kept off the runways where the
  start allows (``World.free_component``), most at the small fields so a typical frame holds >= 5 agents;
- movements: 28-44 per hour (the small fields were 20-24, below their real peak-hour rates);
- separation kept (``descent simulate --keep-separation``; off by default, so the roots behind the published
  figures stay reproducible): ``stand_offset_m`` 55 m puts a stand beside its taxiway node, off the centreline,
  instead of on it, so through traffic passes parked aircraft farther than the 45 m aircraft minimum; and
  ``breakout`` ``"deadlock"`` lets a blocked agent ignore car-following only when the chain of agents it
  follows leads back to it (a real deadlock), or after ``jam_timeout_s`` (a jam through the runway locks),
  where ``"timeout"`` breaks out after ``follow_timeout_s`` behind anything, so a queue behind an aircraft
  holding at its hold line drives into it;
- ``warmup_s`` 30 min: departures take 8-15 min from transponder-on to take-off, so a 15 min warm-up
  left the first hour's departure pipeline part-empty and its take-offs under the hour's demand.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, Tuple

import numpy as np

from descent_pyg.core.airports import AIRPORTS
from descent_pyg.core.keys import KNOTS_TO_MPS

FT = 0.3048
KNOT = KNOTS_TO_MPS  # m/s per knot
NM = 1852.0

Range = Tuple[float, float]


@dataclass(frozen=True)
class SimParams:
    """Every tunable behaviour constant of the simulator (paper-/issue-derived defaults)."""

    dt: float = 1.0
    # taxi
    taxi_speed: Range = (9.0, 15.0)
    taxi_accel: Range = (0.6, 1.0)
    taxi_brake: Range = (1.0, 1.5)
    lat_accel: float = 1.0
    turn_window_m: float = 15.0
    min_turn_speed: float = 2.0
    pushback_speed: float = 1.2
    pushback_len: Range = (25.0, 60.0)
    turn_in_place_s: float = 15.0
    follow_gap_m: float = 60.0
    follow_range_m: float = 150.0
    follow_cone_deg: float = 30.0
    follow_timeout_s: float = 30.0
    breakout: str = "timeout"
    jam_timeout_s: float = 600.0
    stop_prob: float = 0.1
    stop_wait: Range = (5.0, 30.0)
    # runway use
    hold_search_m: float = 250.0
    hold_fallback_m: float = 40.0
    runway_half_width_m: float = 30.0
    runway_group_tol_m: float = 60.0
    interval_merge_m: float = 100.0
    hold_wait_dep: Range = (0.0, 10.0)
    hold_wait_cross: Range = (0.0, 5.0)
    lineup_wait: Range = (3.0, 12.0)
    lineup_len_m: float = 40.0
    entry_search_m: float = 600.0
    # departure
    takeoff_accel: Range = (1.8, 2.4)
    rotate_speed: Range = (70.0, 85.0)
    climb_speed_max: float = 92.0
    climb_accel: float = 0.6
    climb_rate: Range = (8.0, 12.0)
    # arrival
    approach_alt_ft: Range = (1000.0, 2000.0)
    approach_speed: Range = (66.0, 74.0)
    glide_deg: float = 3.0
    touchdown_m: Range = (250.0, 450.0)
    landing_brake: Range = (1.5, 3.0)
    exit_speed: Range = (10.0, 20.0)
    arrival_lock_lead_s: float = 20.0
    # ground vehicles
    vehicle_speed: Range = (5.0, 15.0)
    vehicle_accel: float = 1.0
    vehicle_brake: float = 1.5
    vehicle_trip_m: Range = (600.0, 3000.0)
    # stands
    stand_min_runway_dist_m: float = 300.0
    stand_offset_m: float = 0.0
    parked_dwell: Range = (600.0, 5400.0)
    departure_lead: Range = (10.0, 120.0)
    arrival_dwell: Range = (10.0, 90.0)
    vehicle_dwell: Range = (0.0, 60.0)
    warmup_s: float = 1800.0
    max_brake: float = 3.0

    def draw(self, rng: np.random.Generator, name: str) -> float:
        """Uniform draw from the range called ``name``."""
        lo, hi = getattr(self, name)
        return float(rng.uniform(lo, hi))


# ``descent simulate --keep-separation``: stands beside their nodes, queues that wait (see the module docstring).
KEEP_SEPARATION = SimParams(stand_offset_m=55.0, breakout="deadlock")


@dataclass(frozen=True)
class TrafficLevel:
    """Per-airport traffic volume (per hour unless stated).

    Attributes:
        movements: arrivals + departures per hour (Poisson, half each).
        parked_share: share of the stands holding a long-parked aircraft that broadcasts.
        vehicles: ground-vehicle trips per hour.
        unknown_share: share of tracks reported as Type 2 (unknown).
    """

    movements: float
    parked_share: float
    vehicles: float
    unknown_share: float


# Large hubs get more movements; movement = one arrival or one departure.
TRAFFIC: Dict[str, TrafficLevel] = {
    "KJFK": TrafficLevel(44.0, 0.03, 15.0, 0.08),
    "KLAX": TrafficLevel(44.0, 0.03, 15.0, 0.08),
    "KSFO": TrafficLevel(38.0, 0.03, 13.5, 0.08),
    "KEWR": TrafficLevel(38.0, 0.03, 13.5, 0.08),
    "KBOS": TrafficLevel(36.0, 0.02, 13.5, 0.08),
    "KSEA": TrafficLevel(40.0, 0.03, 28.0, 0.08),
    "KDCA": TrafficLevel(34.0, 0.02, 34.0, 0.08),
    "KMDW": TrafficLevel(34.0, 0.02, 26.0, 0.08),
    "KMSY": TrafficLevel(30.0, 0.07, 36.0, 0.08),
    "PANC": TrafficLevel(28.0, 0.04, 22.0, 0.08),
}

# Stream tags for :func:`rng_stream` (independent generators per purpose).
STREAM_SCHEDULE, STREAM_WIND, STREAM_AGENTS, STREAM_SENSOR = 1, 2, 3, 4


def rng_stream(seed: int, icao: str, day: int, hour: int, stream: int) -> np.random.Generator:
    """Deterministic generator for one (seed, airport, day, hour, purpose); ``hour=-1`` for per-day streams."""
    ss = np.random.SeedSequence([int(seed), AIRPORTS.index(icao.upper()), int(day), int(hour) + 1, int(stream)])
    return np.random.default_rng(ss)

"""Settings of a live session and of its alert logic (defaults named and justified once, here).

Separation minima are centre-to-centre distances by agent class. The aircraft pair uses ICAO Annex 14's
minimum distance between parallel taxiway centrelines for code C (44 m; A320 / B737 class, most of the
simulated and real traffic at these fields), rounded to 45 m; aircraft-vehicle uses the code C taxiway
centreline-to-object distance (26 m) rounded to 30 m; vehicle-vehicle 10 m (a vehicle length and a
half). The simulator's car-following keeps 60 m, so ordinary queues never trip them.

A runway is *occupied* by an agent inside its paved strip (``runway_half_width_m`` of the centreline,
between the paved ends; 30 m is half of a 60 m runway and the simulator's own rule), or on short final:
within ``final_zone_m`` (900 m, about 13 s at approach speed) of a paved end on the extended
centreline, moving towards the runway faster than ``final_min_speed_mps``.

Alert gating (measured on simulated KMDW replays with injected errors, docs/live.md): an
incursion waits until its entrant moves (``entrant_moving_mps``, the ``moving_mps`` of separation): aircraft
standing still (< 1 m/s) took part in 70 % of the false incursion alerts (329 of 470), and the injected
incursions' entrants are already moving off their hold line 10 s before they enter. Conflicts open an
alert only within ``max_lead_s`` (35 s) of the conflict: further ahead the false alerts outnumbered the true
ones by far (median first lead of false incursion alerts 32 s, of true ones 22 s).

``min_probability`` 0.5 and ``confirm_ticks`` 2 (an alert opens once its conflict has been predicted at two
consecutive ticks with a joint probability of at least 0.5) are one point of a measured trade-off
(``descent alerts-eval --operating-points``): on a 2 h replay, 0.3 and 1 tick caught more incursions early
(DESCENT recall 0.95 / 0.64 / 0.41 at 10 / 20 / 30 s) at 630 false incursion alerts per hour; 0.5 and 2 ticks
caught 0.68 / 0.36 / 0.14 at 157 per hour, and cut false separation alerts from 147 to 41 per hour for
0.05–0.09 of separation recall. DESCENT's per-tick probabilities flicker; two ticks remove most one-tick episodes.

Timing (:mod:`descent_pyg.live.clock`): a second closes ``lag_s`` (1.5 s) after its end on the feed's clock:
receivers deliver the reports of different aircraft up to about a second apart, and each second of lag is a
second of latency. A report more than ``max_skew_s`` (30 s) from the clock is implausible: a 10 s update rate
puts an agent's report at most about 10 s ahead of the agents' median report time, and an hour-off or
unit-confused timestamp is far beyond it; ``resync_reports`` (10) agreeing implausible reports in a row move
the clock (a feed outage). Staleness (:mod:`descent_pyg.live.tracks`): an agent is stale after ``stale_s``
(11 s: OpenSky's 10 s rate plus a second) without a report, and dropped after ``silence_s`` (15 s).

Each agent's scene holds at most ``context_agents`` agents, the nearest (16: the simulated training scenes
hold 5 agents at the median and 17 at the 99th percentile; see :class:`~descent_pyg.live.scenes.LiveScenes`).
"""

from __future__ import annotations

from dataclasses import dataclass

from descent_pyg.live.clock import DEFAULT_LAG_S, DEFAULT_MAX_SKEW_S, DEFAULT_RESYNC_REPORTS
from descent_pyg.live.tracks import DEFAULT_SILENCE_S, DEFAULT_STALE_S
from descent_pyg.maps.runway_zones import ZoneGeometry

_ZONES = ZoneGeometry()  # the runway-zone defaults live with the geometry (maps/runway_zones.py)


@dataclass(frozen=True)
class LiveConfig:
    """Live-session and alert settings (metres, seconds, probabilities)."""

    silence_s: float = DEFAULT_SILENCE_S
    stale_s: float = DEFAULT_STALE_S
    lag_s: float = DEFAULT_LAG_S
    max_skew_s: float = DEFAULT_MAX_SKEW_S
    resync_reports: int = DEFAULT_RESYNC_REPORTS
    context_agents: int = 16
    sep_aircraft_m: float = 45.0
    sep_mixed_m: float = 30.0
    sep_vehicle_m: float = 10.0
    moving_mps: float = 1.0
    runway_half_width_m: float = _ZONES.runway_half_width_m
    final_zone_m: float = _ZONES.final_zone_m
    final_half_width_m: float = _ZONES.final_half_width_m
    final_min_speed_mps: float = _ZONES.final_min_speed_mps
    min_probability: float = 0.5
    confirm_ticks: int = 2
    max_lead_s: float = 35.0
    entrant_moving_mps: float = 1.0
    clear_ticks: int = 3
    update_probability: float = 0.1
    update_time_s: float = 3.0

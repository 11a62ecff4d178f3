"""Per-agent tracks resampled to Amelia's 1 Hz, with the data pipeline's interpolation flags.

AmeliaSWIM's processing (docs/format.md §1.1), per track: reports in one second are averaged; a second
holding a report is ``[ORG]``, any other second is ``[INT]`` and filled by linear interpolation (heading
unwrapped first); raw feeds then get the centred rolling mean of 5 (``min_periods=1``) on altitude, speed
and heading. Amelia CSV rows are already processed, so they are used as they are (their ``[INT]`` flags
kept, the last row held after a track's end).

Positions of raw feeds come from each agent's constant-velocity Kalman filter
(:mod:`descent_pyg.live.estimate`): a second's position is the filter's estimate at that second (a report
at 100.7 s moves back 0.7 s along the estimated velocity), seconds between reports are interpolated, and
seconds after an agent's newest report are extrapolated along its velocity (``[INT]``, at most ``stale_s``
seconds, then held), so the current position has no smoothing lag and a sparse feed (a report every 5 or
10 s) still fills the history. A report the filter gates out is a ``position_jump``.

Each agent's data age at a tick is the tick minus its newest report at or before it; past ``stale_s`` the
agent is flagged stale, and past ``silence_s`` without a report it is dropped.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Tuple

import numpy as np

from descent_pyg.core.airports import Airport
from descent_pyg.core.keys import SEQ_FIELDS
from descent_pyg.live.estimate import CvKalman, FilterParams, velocity_xy
from descent_pyg.live.feed import BadLine, Report
from descent_pyg.live.identity import Identities
from descent_pyg.sim.sensor import SMOOTH_WINDOW, rolling_mean

log = logging.getLogger(__name__)

DEFAULT_SILENCE_S = 15.0
DEFAULT_STALE_S = 11.0
# Per-second accumulator columns: sums (N .. Y), then max (ORG, TLAST) and the filter's estimate (EX .. VY).
_N, _SPEED, _SIN, _COS, _HDG, _LAT, _LON, _ALT, _X, _Y, _ORG, _TLAST, _EX, _EY, _VX, _VY, _HASV = range(17)
_SUMS = slice(_N, _ORG)


@dataclass
class AgentTrack:
    """The seconds of one agent (newest last); ``kf`` is its filter (raw feeds) or ``None`` (Amelia CSV)."""

    agent: int
    type_code: int
    kf: Optional[CvKalman] = None
    secs: List[int] = field(default_factory=list)
    rows: List[np.ndarray] = field(default_factory=list)
    last_t: float = -math.inf
    times_in_last: set = field(default_factory=set)

    def check(self, rep: Report) -> None:
        """Per-agent order: raises :class:`BadLine` ``out_of_order`` / ``duplicate``."""
        if rep.t < self.last_t:
            raise BadLine("out_of_order", f"agent {rep.agent}: time {rep.t} before its report at {self.last_t}")
        if rep.t in self.times_in_last:
            raise BadLine("duplicate", f"agent {rep.agent}: time {rep.t} again")

    def add(self, rep: Report, xy_m: np.ndarray) -> None:
        """Fold in one report at ``xy_m [2]`` (checked and gated by :meth:`TrackStore.add`)."""
        sec = int(math.floor(rep.t))
        h = math.radians(rep.heading_deg)
        vec = np.zeros(17)
        vec[:_ORG] = [1.0, rep.speed_kt, math.sin(h), math.cos(h), rep.heading_deg, rep.lat, rep.lon, rep.alt_ft,
                      xy_m[0] / 1000.0, xy_m[1] / 1000.0]
        vec[_ORG], vec[_TLAST] = float(rep.org), rep.t
        if self.kf is not None:
            self.kf.update(rep.t, xy_m, velocity_xy(rep.speed_kt, rep.heading_deg) if rep.has_velocity else None)
            vec[_EX:_EY + 1] = self.kf.position_at(float(sec))
            vec[_VX:_VY + 1] = self.kf.state[2:]
            vec[_HASV] = float(rep.has_velocity)
        if self.secs and sec == self.secs[-1]:
            row = self.rows[-1]
            row[_SUMS] += vec[_SUMS]
            row[_ORG], row[_TLAST] = max(row[_ORG], vec[_ORG]), max(row[_TLAST], vec[_TLAST])
            row[_EX:_VY + 1] = vec[_EX:_VY + 1]
            row[_HASV] = max(row[_HASV], vec[_HASV])
        else:
            self.secs.append(sec)
            self.rows.append(vec)
            self.times_in_last = set()
        self.times_in_last.add(rep.t)
        self.last_t = max(self.last_t, rep.t)

    def last_position(self) -> np.ndarray:
        """``[2]`` m: the newest second's position (the filter's estimate for raw feeds)."""
        row = self.rows[-1]
        return row[_EX:_EY + 1] if self.kf is not None else row[[_X, _Y]] * 1000.0 / row[_N]

    def prune(self, before: int) -> None:
        """Forget seconds older than ``before``, keeping the newest one before it (it fills the first steps)."""
        k = 0
        while k < len(self.secs) - 1 and self.secs[k + 1] < before:
            k += 1
        del self.secs[:k], self.rows[:k]


@dataclass
class Window:
    """The tracked agents at tick ``t`` over the last ``H`` seconds.

    Shapes:
        agent_ids, type_codes ``[N]``; seq ``[N, H, 9]`` (SEQ order: Speed kt, Heading deg, Lat, Lon,
        Range km, Bearing rad, x km, y km, z normalised; NaN before an agent's first report);
        org ``[N, H]`` True at ``[ORG]`` seconds; present ``[N, H]``; reports ``[N]`` report seconds in the
        look-back (``H + silence_s`` seconds); age_s ``[N]`` data age; stale ``[N]`` age beyond ``stale_s``;
        velocity ``[N]`` the newest report of a raw feed carried ground speed and track (the state is known).
    """

    t: int
    agent_ids: np.ndarray
    type_codes: np.ndarray
    seq: np.ndarray
    org: np.ndarray
    present: np.ndarray
    reports: Optional[np.ndarray] = None
    age_s: Optional[np.ndarray] = None
    stale: Optional[np.ndarray] = None
    velocity: Optional[np.ndarray] = None

    def __post_init__(self) -> None:
        n = len(self.agent_ids)
        if self.reports is None:
            self.reports = self.org.sum(1) if n else np.zeros(0, np.int64)
        if self.age_s is None:
            self.age_s = np.zeros(n)
        if self.stale is None:
            self.stale = np.zeros(n, dtype=bool)
        if self.velocity is None:
            self.velocity = np.zeros(n, dtype=bool)

    @property
    def num_agents(self) -> int:
        return int(len(self.agent_ids))

    def rows(self, rows: np.ndarray) -> "Window":
        """The window of the agents at ``rows``."""
        return Window(self.t, self.agent_ids[rows], self.type_codes[rows], self.seq[rows], self.org[rows],
                      self.present[rows], self.reports[rows], self.age_s[rows], self.stale[rows], self.velocity[rows])


class TrackStore:
    """All agents' tracks at one airport.

    Args:
        airport: the registry entry (frame for x/y).
        z_bounds: ``(min, max)`` altitude (ft) for the normalised z (as the data pipeline's limits.json).
        hist_len: history seconds ``H`` of a window.
        silence_s: an agent without a report for longer than this is dropped.
        smooth: a raw feed (filter, gate, rolling mean); ``False`` for processed Amelia CSV rows.
        stale_s: data age beyond which an agent is flagged stale (and extrapolation stops).
        filter_params: the state estimator's settings.
    """

    def __init__(self, airport: Airport, z_bounds: Tuple[float, float], hist_len: int,
                 silence_s: float = DEFAULT_SILENCE_S, smooth: bool = True, stale_s: float = DEFAULT_STALE_S,
                 filter_params: FilterParams = FilterParams()) -> None:
        self.airport, self.frame = airport, airport.frame
        self.z_min, self.z_max = z_bounds
        self.hist_len, self.silence_s, self.smooth, self.stale_s = hist_len, silence_s, smooth, stale_s
        self.filter_params = filter_params
        self.tracks: Dict[int, AgentTrack] = {}
        self.identities = Identities(self._distance)
        self.dropped_silent = 0

    def _distance(self, agent: int, xy_m: np.ndarray) -> float:
        tr = self.tracks.get(agent)
        return float(np.linalg.norm(tr.last_position() - xy_m)) if tr is not None and tr.rows else math.inf

    def add(self, rep: Report) -> None:
        """Accept one report (raises :class:`BadLine` ``duplicate`` / ``out_of_order`` / ``position_jump``);
        sets ``rep.agent`` to the resolved agent id."""
        if rep.xy_km is None:
            x, y = self.frame.latlon_to_xy_km(np.array([rep.lat]), np.array([rep.lon]))
            rep.xy_km = (float(x[0]), float(y[0]))
        xy_m = np.array(rep.xy_km) * 1000.0
        rep.agent = self.identities.resolve(rep, xy_m)
        track = self.tracks.get(rep.agent)
        if track is None:
            kf = CvKalman(self.filter_params) if self.smooth else None
            track = self.tracks[rep.agent] = AgentTrack(rep.agent, rep.type_code, kf)
        track.check(rep)
        if track.kf is not None and not track.kf.accepts(rep.t, xy_m):
            raise BadLine("position_jump", f"agent {rep.agent}: latitude/longitude {rep.lat:.6f}, {rep.lon:.6f} "
                          f"{np.linalg.norm(track.kf.position_at(rep.t) - xy_m):.0f} m from its track")
        if rep.type_code != 0:
            track.type_code = rep.type_code
        track.add(rep, xy_m)

    def expire(self, t: int) -> None:
        """Drop agents silent for more than ``silence_s`` at time ``t`` and forget seconds no window needs."""
        for agent in [a for a, tr in self.tracks.items() if t - tr.last_t > self.silence_s]:
            del self.tracks[agent]
            self.identities.forget(agent)
            self.dropped_silent += 1
            log.debug("agent %d dropped after %.0f s of silence", agent, self.silence_s)
        keep_from = t - self.hist_len - int(self.silence_s) - SMOOTH_WINDOW
        for tr in self.tracks.values():
            tr.prune(keep_from)

    def reset(self) -> None:
        """Forget every track (the feed's clock jumped back)."""
        for agent in list(self.tracks):
            self.identities.forget(agent)
        self.tracks = {}

    def labels(self, agent: int) -> Tuple[str, str]:
        """``(icao24, callsign)`` of an agent (empty strings for Amelia CSV rows)."""
        return self.identities.labels.get(agent, ("", ""))

    def window(self, t: int) -> Window:
        """The agents with a report at or before ``t`` (and not silent), resampled over ``[t-H+1, t]``."""
        h = self.hist_len
        steps = np.arange(t - h + 1, t + 1)
        parts = []
        for agent in sorted(self.tracks):
            tr = self.tracks[agent]
            use = [k for k, s in enumerate(tr.secs) if s <= t]
            if not use or t - tr.secs[use[-1]] > self.silence_s:
                continue
            parts.append((agent, tr.type_code) + self._resample(tr, use, steps))
        if not parts:
            return Window(t, np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, h, len(SEQ_FIELDS))),
                          np.zeros((0, h), bool), np.zeros((0, h), bool))
        cols = list(zip(*parts))
        age = np.array(cols[6])
        return Window(t, np.array(cols[0], dtype=np.int64), np.array(cols[1], dtype=np.int64), np.stack(cols[2]),
                      np.stack(cols[3]), np.stack(cols[4]), np.array(cols[5], dtype=np.int64), age, age > self.stale_s,
                      np.array(cols[7], dtype=bool))

    def _resample(self, tr: AgentTrack, use: List[int], steps: np.ndarray) -> tuple:
        """``(seq [H, 9], org [H], present [H], report seconds in the look-back, data age s, velocity reported)`` of
        one agent."""
        t = int(steps[-1])
        secs = np.array([tr.secs[k] for k in use], dtype=np.float64)
        acc = np.stack([tr.rows[k] for k in use])  # [S, 16]
        n = acc[:, _N]
        heading = np.where(n == 1, acc[:, _HDG], np.degrees(np.arctan2(acc[:, _SIN], acc[:, _COS])))
        cols = {"Speed": acc[:, _SPEED] / n, "Heading": np.degrees(np.unwrap(np.radians(heading))),
                "Lat": acc[:, _LAT] / n, "Lon": acc[:, _LON] / n, "Altitude": acc[:, _ALT] / n,
                "x": acc[:, _X] / n, "y": acc[:, _Y] / n}
        back = tr.kf is not None and acc[0, _HASV] > 0  # a new raw track: its history extrapolated back
        grid = np.arange(min(secs[0], steps[0]) if back else secs[0], t + 1)  # every second to the tick
        filled = {k: np.interp(grid, secs, v) for k, v in cols.items()}
        if tr.kf is not None:
            for k in ("Altitude", "Speed", "Heading"):
                filled[k] = rolling_mean(filled[k])
            xy = self._positions(grid, secs, acc) / 1000.0  # [G, 2] km
            filled["x"], filled["y"] = xy[:, 0], xy[:, 1]
        inside = steps >= grid[0]
        sel = np.clip(np.searchsorted(grid, steps), 0, len(grid) - 1)
        v = {k: np.where(inside, arr[sel], np.nan) for k, arr in filled.items()}
        if tr.kf is not None:
            lat, lon = self.frame.xy_km_to_latlon(np.nan_to_num(v["x"]), np.nan_to_num(v["y"]))
            v["Lat"], v["Lon"] = np.where(inside, lat, np.nan), np.where(inside, lon, np.nan)
        elif not np.isfinite(v["x"][inside]).all():
            x, y = self.frame.latlon_to_xy_km(np.nan_to_num(v["Lat"]), np.nan_to_num(v["Lon"]))
            v["x"], v["y"] = np.where(inside, x, np.nan), np.where(inside, y, np.nan)
        rng, brg = np.hypot(v["x"], v["y"]), np.arctan2(v["y"], v["x"])
        z = (v["Altitude"] - self.z_min) / (self.z_max - self.z_min)
        seq = np.stack([v["Speed"], np.mod(v["Heading"], 360.0), v["Lat"], v["Lon"], rng, brg, v["x"], v["y"], z], -1)
        org_secs = secs[acc[:, _ORG] > 0]
        org = np.isin(steps, org_secs)
        recent = int(np.sum(org_secs > t - self.hist_len - self.silence_s))
        return seq, org, inside, recent, max(0.0, t - float(acc[-1, _TLAST])), bool(acc[-1, _HASV] > 0)

    def _positions(self, grid: np.ndarray, secs: np.ndarray, acc: np.ndarray) -> np.ndarray:
        """``[G, 2]`` m: the filter's per-second estimates, interpolated between report seconds, extrapolated along
        the newest velocity after them (for at most ``stale_s``) and along the first one before them."""
        pos = np.stack([np.interp(grid, secs, acc[:, c]) for c in (_EX, _EY)], -1)
        ahead = np.clip(grid - secs[-1], 0.0, self.stale_s)  # [G]
        behind = np.clip(secs[0] - grid, 0.0, None)  # [G] seconds before the first report (new tracks)
        return pos + ahead[:, None] * acc[-1, _VX:_VY + 1][None, :] - behind[:, None] * acc[0, _VX:_VY + 1][None, :]

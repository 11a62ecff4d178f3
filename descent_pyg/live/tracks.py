"""Per-agent tracks resampled to Amelia's 1 Hz, with the data pipeline's interpolation flags.

AmeliaSWIM's processing (docs/format.md §1.1), per track: reports in one second are averaged; a second
holding a report is ``[ORG]``, any other second is ``[INT]`` and filled by linear interpolation (heading
unwrapped first); raw feeds then get the centred rolling mean of 5 (``min_periods=1``) on altitude,
speed, heading, lat and lon, and x/y are recomputed from the smoothed lat/lon. Amelia CSV rows are
already processed, so they are used as they are (their ``[INT]`` flags kept). Live differences, by
necessity: the newest seconds are smoothed with the data they have (pandas' edge rule), and an agent
whose newest report is older than the tick holds its last value (``[INT]``) until it falls silent for
``silence_s`` and is dropped.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Dict, List, Tuple

import numpy as np

from descent_pyg.core.airports import Airport
from descent_pyg.core.keys import SEQ_FIELDS
from descent_pyg.live.feed import BadLine, Report
from descent_pyg.sim.sensor import SMOOTH_WINDOW, rolling_mean

log = logging.getLogger(__name__)

DEFAULT_SILENCE_S = 10.0
# Per-second accumulator columns.
_N, _SPEED, _SIN, _COS, _HDG, _LAT, _LON, _ALT, _X, _Y, _ORG = range(11)


@dataclass
class AgentTrack:
    """The resampled seconds of one agent (newest last), plus the second still accumulating reports."""

    agent: int
    type_code: int
    secs: List[int] = field(default_factory=list)
    rows: List[np.ndarray] = field(default_factory=list)
    last_t: float = -math.inf
    times_in_last: set = field(default_factory=set)

    def add(self, rep: Report) -> None:
        sec = int(math.floor(rep.t))
        if self.secs and sec < self.secs[-1]:
            raise BadLine("out_of_order", f"agent {rep.agent} at {rep.t} after {self.last_t}")
        if self.secs and sec == self.secs[-1] and rep.t in self.times_in_last:
            raise BadLine("duplicate", f"agent {rep.agent} at {rep.t} again")
        h = math.radians(rep.heading_deg)
        x, y = rep.xy_km if rep.xy_km is not None else (math.nan, math.nan)
        vec = np.array([1.0, rep.speed_kt, math.sin(h), math.cos(h), rep.heading_deg, rep.lat, rep.lon, rep.alt_ft,
                        x, y, float(rep.org)])
        if self.secs and sec == self.secs[-1]:
            row = self.rows[-1]
            row[:_ORG] += vec[:_ORG]
            row[_ORG] = max(row[_ORG], vec[_ORG])
        else:
            self.secs.append(sec)
            self.rows.append(vec)
            self.times_in_last = set()
        self.times_in_last.add(rep.t)
        self.last_t = max(self.last_t, rep.t)

    def prune(self, before: int) -> None:
        """Forget seconds older than ``before`` (keeps at least the newest one)."""
        k = 0
        while k < len(self.secs) - 1 and self.secs[k] < before:
            k += 1
        del self.secs[:k], self.rows[:k]


@dataclass
class Window:
    """The tracked agents at tick ``t`` over the last ``H`` seconds.

    Shapes:
        agent_ids, type_codes ``[N]``; seq ``[N, H, 9]`` (SEQ order: Speed kt, Heading deg, Lat, Lon,
        Range km, Bearing rad, x km, y km, z normalised; NaN before an agent's first report);
        org ``[N, H]`` True at ``[ORG]`` seconds; present ``[N, H]``.
    """

    t: int
    agent_ids: np.ndarray
    type_codes: np.ndarray
    seq: np.ndarray
    org: np.ndarray
    present: np.ndarray

    @property
    def num_agents(self) -> int:
        return int(len(self.agent_ids))


class TrackStore:
    """All agents' tracks at one airport.

    Args:
        airport: the registry entry (frame for x/y).
        z_bounds: ``(min, max)`` altitude (ft) for the normalised z (as the data pipeline's limits.json).
        hist_len: history seconds ``H`` of a window.
        silence_s: an agent without a report for longer than this is dropped.
        smooth: apply Amelia's rolling mean (raw feeds); ``False`` for processed Amelia CSV rows.
    """

    def __init__(self, airport: Airport, z_bounds: Tuple[float, float], hist_len: int,
                 silence_s: float = DEFAULT_SILENCE_S, smooth: bool = True) -> None:
        self.airport, self.frame = airport, airport.frame
        self.z_min, self.z_max = z_bounds
        self.hist_len, self.silence_s, self.smooth = hist_len, silence_s, smooth
        self.tracks: Dict[int, AgentTrack] = {}
        self.dropped_silent = 0

    def add(self, rep: Report) -> None:
        """Accept one report (raises :class:`BadLine` ``duplicate`` / ``out_of_order``)."""
        track = self.tracks.get(rep.agent)
        if track is None:
            track = self.tracks[rep.agent] = AgentTrack(rep.agent, rep.type_code)
        track.add(rep)

    def expire(self, t: int) -> None:
        """Drop agents silent for more than ``silence_s`` at time ``t`` and forget seconds no window needs."""
        for agent in [a for a, tr in self.tracks.items() if t - tr.last_t > self.silence_s]:
            del self.tracks[agent]
            self.dropped_silent += 1
            log.debug("agent %d dropped after %.0f s of silence", agent, self.silence_s)
        keep_from = t - self.hist_len - SMOOTH_WINDOW
        for tr in self.tracks.values():
            tr.prune(keep_from)

    def window(self, t: int) -> Window:
        """The agents with a report at or before ``t`` (and not silent), resampled over ``[t-H+1, t]``."""
        h = self.hist_len
        steps = np.arange(t - h + 1, t + 1)
        ids, types, seqs, orgs, pres = [], [], [], [], []
        for agent in sorted(self.tracks):
            tr = self.tracks[agent]
            use = [k for k, s in enumerate(tr.secs) if s <= t]
            if not use or t - tr.secs[use[-1]] > self.silence_s:
                continue
            seq, org, present = self._resample(tr, use, steps)
            ids.append(agent)
            types.append(tr.type_code)
            seqs.append(seq)
            orgs.append(org)
            pres.append(present)
        n = len(ids)
        return Window(t, np.array(ids, dtype=np.int64), np.array(types, dtype=np.int64),
                      np.stack(seqs) if n else np.zeros((0, h, len(SEQ_FIELDS))),
                      np.stack(orgs) if n else np.zeros((0, h), bool), np.stack(pres) if n else np.zeros((0, h), bool))

    def _resample(self, tr: AgentTrack, use: List[int], steps: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        secs = np.array([tr.secs[k] for k in use], dtype=np.float64)
        acc = np.stack([tr.rows[k] for k in use])  # [S, 11]
        n = acc[:, _N]
        heading = np.where(n == 1, acc[:, _HDG], np.degrees(np.arctan2(acc[:, _SIN], acc[:, _COS])))
        cols = {"Speed": acc[:, _SPEED] / n, "Heading": np.degrees(np.unwrap(np.radians(heading))),
                "Lat": acc[:, _LAT] / n, "Lon": acc[:, _LON] / n, "Altitude": acc[:, _ALT] / n,
                "x": acc[:, _X] / n, "y": acc[:, _Y] / n}
        grid = np.arange(secs[0], steps[-1] + 1)  # every second from the first report to the tick
        filled = {k: np.interp(grid, secs, v) for k, v in cols.items()}
        if self.smooth:
            for k in ("Altitude", "Speed", "Heading", "Lat", "Lon"):
                filled[k] = rolling_mean(filled[k])
        sel = np.searchsorted(grid, steps)
        inside = steps >= grid[0]
        sel = np.clip(sel, 0, len(grid) - 1)
        v = {k: np.where(inside, arr[sel], np.nan) for k, arr in filled.items()}
        if self.smooth or not np.isfinite(v["x"][inside]).all():
            x, y = self.frame.latlon_to_xy_km(np.nan_to_num(v["Lat"]), np.nan_to_num(v["Lon"]))
            v["x"], v["y"] = np.where(inside, x, np.nan), np.where(inside, y, np.nan)
        rng, brg = np.hypot(v["x"], v["y"]), np.arctan2(v["y"], v["x"])
        z = (v["Altitude"] - self.z_min) / (self.z_max - self.z_min)
        seq = np.stack([v["Speed"], np.mod(v["Heading"], 360.0), v["Lat"], v["Lon"], rng, brg, v["x"], v["y"], z], -1)
        org = np.zeros(len(steps), dtype=bool)
        have = np.isin(steps, secs[acc[:, _ORG] > 0])
        org[have] = True
        return seq, org, inside

"""True conflict events of a recorded root: from the recorded tracks, by the alert logic's own geometry,
and from the simulator's side file (``ROOT/injected_events/<icao>.jsonl``) where present.

From the tracks (every second of one Amelia CSV):

- *separation*: a pair within its class minimum (:func:`~descent_pyg.live.zones.separation_minima`) at the
  same second, at least one of them moving (``moving_mps``), as :func:`~descent_pyg.live.alerts.separation_candidates`;
- *runway incursion*: a pair occupying one runway (:func:`~descent_pyg.live.zones.occupancy`) at the same
  second, not both on it the second before (one is entering), unless one has passed the other and runs away
  from it (:func:`~descent_pyg.live.zones.apart_on_runway`: a crossing behind a departure that has rolled past). The alerts
  (:func:`~descent_pyg.live.alerts.incursion_candidates`) also count a runway as used by an agent on a crossing
  runway before the intersection; the tracks are not searched for that case, because the simulator allows some
  of it (a landing books a runway it crosses only around the intersection), and its side file names the
  injected ones.

An event is a run of such seconds (gaps shorter than ``clear_ticks`` closed, as an alert episode
stays open), dated by its first second. An event whose two agents were not both tracked for
``min_history_s`` seconds before it is kept aside (``unwarnable``): no predictor had a track to project.
A side-file event of the same kind and pair within ``match_s`` of a track event marks it ``both``;
otherwise it is added (``side_file``). Either way the event takes the side file's ``cause`` (an injected
incursion's ``missed_hold`` / ``held_then_entered``, :mod:`descent_pyg.sim.errors`) where it gives one.
An injected incursion is *seen* (``seen_t``) at the later of its decision and the first second by which both its
agents had been in the file for ``min_history_s`` seconds running: no logic reading the feed can warn before
(an arrival that owns the runway is often still outside the airport's fence when the entrant decides to go).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from descent_pyg.core import keys as K
from descent_pyg.data.amelia_csv import TrackFile
from descent_pyg.live.alerts import INCURSION, SEPARATION
from descent_pyg.live.config import LiveConfig
from descent_pyg.live.zones import RunwayZones, apart_on_runway, axis_coords, occupancy, separation_minima
from descent_pyg.sim.errors import read_events

MATCH_S = 10


@dataclass
class TrueEvent:
    """One true conflict (``t``: unix s of its first second; ``xy``: place, m north / east).

    ``cause``: the side file's cause of an injected incursion, or ``""``; ``decided_t``: the side file's unix
    second at which the injected error was decided (``None`` elsewhere; see :mod:`descent_pyg.sim.errors`);
    ``seen_t``: where ``decided_t`` is known, the later of it and the first second both agents had been tracked
    for ``min_history_s`` seconds (:func:`root_events`; ``None`` where they never were).
    """

    kind: str
    agents: Tuple[int, int]
    runway: str
    t: int
    xy: np.ndarray
    source: str = "tracks"
    warnable: bool = True
    cause: str = ""
    decided_t: Optional[int] = None
    seen_t: Optional[int] = None

    def record(self) -> Dict[str, object]:
        return {"kind": self.kind, "agents": list(self.agents), "runway": self.runway or None, "t": int(self.t),
                "x_m": round(float(self.xy[0]), 1), "y_m": round(float(self.xy[1]), 1), "source": self.source,
                "warnable": self.warnable, "cause": self.cause or None, "decided_t": self.decided_t,
                "seen_t": self.seen_t}


def _onsets(active: np.ndarray, gap: int) -> np.ndarray:
    """First seconds of the runs of ``active`` (runs apart by fewer than ``gap`` seconds merged). ``[T]`` -> ``[E]``."""
    idx = np.flatnonzero(active)
    if len(idx) == 0:
        return idx
    return idx[np.r_[True, np.diff(idx) > gap]]


def track_positions(tf: TrackFile) -> Tuple[np.ndarray, np.ndarray]:
    """World metres ``[N, T, 2]`` (NaN where absent) and speed m/s ``[N, T]``."""
    xy = tf.values[..., [K.SEQ_X, K.SEQ_Y]] * 1000.0
    xy = np.where(tf.present[..., None], xy, np.nan)
    return xy, np.where(tf.present, tf.values[..., K.SEQ_SPEED] * K.KNOTS_TO_MPS, 0.0)


def _tracked_since(present: np.ndarray, i: int, j: int, s: int, need: int) -> bool:
    lo = s - need
    return lo >= 0 and bool(present[i, lo:s].all() and present[j, lo:s].all())


def track_events(tf: TrackFile, zones: RunwayZones, cfg: LiveConfig, min_history_s: int) -> List[TrueEvent]:
    """Every separation and incursion event of one recorded file (see the module docstring)."""
    xy, speed = track_positions(tf)
    times = tf.unix_start + tf.frames.astype(np.int64)
    moving = speed >= cfg.moving_mps
    dmin = separation_minima(tf.agent_type, cfg)
    occ = occupancy(xy, zones, cfg)  # [N, R, T]
    along, _, v_along = axis_coords(xy, zones)  # [N, R, T]
    ids = tf.agent_ids.astype(np.int64)
    out: List[TrueEvent] = []

    def add(kind: str, i: int, j: int, runway: str, onsets: np.ndarray, place: np.ndarray) -> None:
        for s in onsets:
            pair = tuple(sorted((int(ids[i]), int(ids[j]))))
            out.append(TrueEvent(kind, pair, runway, int(times[s]), place[s], "tracks",
                                 _tracked_since(tf.present, i, j, int(s), min_history_s)))

    for i in range(tf.num_agents - 1):
        j = np.arange(i + 1, tf.num_agents)
        d = np.linalg.norm(xy[j] - xy[i][None], axis=-1)  # [M, T], NaN where either is absent
        close = (d < dmin[i, j][:, None]) & (moving[i][None] | moving[j])
        for m in np.flatnonzero(close.any(1)):
            add(SEPARATION, i, int(j[m]), "", _onsets(close[m], cfg.clear_ticks), 0.5 * (xy[i] + xy[j[m]]))
    for r, name in enumerate(zones.names):
        users = np.flatnonzero(occ[:, r].any(1))
        for a, i in enumerate(users):
            for j in users[a + 1:]:
                both = occ[i, r] & occ[j, r] & ~apart_on_runway(along[i, r], v_along[i, r], along[j, r], v_along[j, r], cfg)
                start = both & ~np.r_[False, both[:-1]]
                onsets = _onsets(start, cfg.clear_ticks)
                entrant = np.where(np.r_[False, occ[i, r, :-1]][:, None], xy[j], xy[i])
                add(INCURSION, int(i), int(j), name, onsets, entrant)
    return out


def merge_side_file(events: List[TrueEvent], side: Optional[Sequence[Dict]], t_range: Tuple[int, int],
                    match_s: int = MATCH_S) -> List[TrueEvent]:
    """Track events plus the side file's events inside ``t_range`` (``[start, end)`` unix s)."""
    out = list(events)
    for ev in side or []:
        if not t_range[0] <= ev["t"] < t_range[1] or ev.get("kind") not in (SEPARATION, INCURSION):
            continue
        pair = tuple(sorted(int(a) for a in ev["agents"]))
        near = [e for e in out if e.kind == ev["kind"] and e.agents == pair and abs(e.t - ev["t"]) <= match_s]
        cause = str(ev.get("cause") or "")
        decided = int(ev["decided_t"]) if "decided_t" in ev else None
        if near:
            for e in near:
                e.source = "both" if e.source == "tracks" else e.source
                e.cause = e.cause or cause
                e.decided_t = e.decided_t if e.decided_t is not None else decided
        else:
            out.append(TrueEvent(ev["kind"], pair, ev.get("runway") or "", int(ev["t"]),
                                 np.array([ev.get("x_m", np.nan), ev.get("y_m", np.nan)], dtype=float), "side_file",
                                 cause=cause, decided_t=decided))
    return sorted(out, key=lambda e: (e.t, e.kind, e.agents))


def tracked_together_from(tf: TrackFile, pair: Tuple[int, int], need: int) -> Optional[int]:
    """The first unix second by which both agents of ``pair`` had been in ``tf`` for ``need`` seconds running
    (the seconds ``t - need .. t - 1``), or ``None``."""
    index = {int(a): k for k, a in enumerate(tf.agent_ids)}
    if pair[0] not in index or pair[1] not in index:
        return None
    both = (tf.present[index[pair[0]]] & tf.present[index[pair[1]]]).astype(np.int64)
    if need <= 0:
        return int(tf.unix_start + tf.frames[0])
    run = np.convolve(both, np.ones(need, dtype=np.int64), "valid") == need  # [T - need + 1]: seconds k .. k+need-1
    k = np.flatnonzero(run[: len(both) - need])
    return None if len(k) == 0 else int(tf.unix_start + tf.frames[k[0] + need])


def root_events(root: Path, icao: str, tf: TrackFile, zones: RunwayZones, cfg: LiveConfig,
                min_history_s: int) -> List[TrueEvent]:
    """The true events of one recorded file: its tracks' events and the side file's inside its window, each
    injected incursion with its ``seen_t``."""
    t_range = (int(tf.unix_start + tf.frames[0]), int(tf.unix_start + tf.frames[-1]) + 1)
    events = merge_side_file(track_events(tf, zones, cfg, min_history_s), read_events(root, icao), t_range)
    for e in events:
        if e.decided_t is not None:
            first = tracked_together_from(tf, e.agents, min_history_s)
            e.seen_t = None if first is None else max(e.decided_t, first)
    return events

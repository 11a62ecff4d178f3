"""Injected operational errors (``descent simulate --inject-errors P``) and the side file of the true events.

Without the option the simulator never creates an :class:`ErrorInjector`, draws nothing from its
stream and writes byte-identical output. With it:

- *runway incursion*: an aircraft or vehicle that has stopped at a crossing's hold line while the
  runway's lock is owned by another agent proceeds anyway with probability ``incursion_p`` (it never
  takes the lock); the event is the second it enters the runway stretch, against the lock owner;
- *closing on the one ahead*: each departure and arrival keeps only ``close_gap_m`` behind the agent it
  follows with probability ``close_follow_p``; each first approach within ``AIRCRAFT_SEPARATION_M`` of
  another ground agent is an event.

Events go to ``ROOT/injected_events/<icao>.jsonl``: ``kind``, ``t`` (unix s), ``agents`` [errant, other],
``runway`` (incursions), ``x_m`` / ``y_m`` (metres north / east of the reference point).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import numpy as np

# ICAO Annex 14 minimum distance between parallel taxiway centrelines for code C aircraft (44 m), rounded.
AIRCRAFT_SEPARATION_M = 45.0
EVENTS_DIR = "injected_events"
STREAM_ERRORS = 5


@dataclass(frozen=True)
class ErrorParams:
    """Rates of the injected errors (probabilities per opportunity) and the errant following gap (m)."""

    incursion_p: float = 0.0
    close_follow_p: float = 0.0
    close_gap_m: float = 12.0


class ErrorInjector:
    """Decides the errors of one airport-day and records their events (times relative to the first hour).

    Args:
        params: the rates.
        rng: the errors' own random stream (the other streams are untouched).
        runway_names: names of the airfield's runways, by lock index.
    """

    def __init__(self, params: ErrorParams, rng: np.random.Generator, runway_names: Sequence[str]) -> None:
        self.p, self.rng, self.names = params, rng, list(runway_names)
        self.events: List[Dict] = []
        self.pending: Dict[int, tuple] = {}  # agent id -> (gate, owner ids)
        self.errant: List[int] = []

    def assign(self, agent: object) -> None:
        """At spawn: maybe make a departure / arrival close on the one ahead."""
        if agent.plan is not None and agent.plan.kind in ("departure", "arrival") and self.rng.random() < self.p.close_follow_p:
            agent.follow_gap_m = self.p.close_gap_m
            self.errant.append(agent.id)

    def incursion(self, agent: object, gate: object, t: int, locks: object) -> bool:
        """At a crossing's hold line, after the hold time: proceed onto an occupied runway?"""
        if gate.role != "crossing" or getattr(gate, "error_drawn", False) or locks.is_free(gate.groups, agent.id):
            return False
        gate.error_drawn = True  # one draw per held crossing, not one per second of waiting
        if self.rng.random() >= self.p.incursion_p:
            return False
        owners = sorted({locks.owner[g] for g in gate.groups if locks.owner[g] not in (None, agent.id)})
        self.pending[agent.id] = (gate, owners)
        return True

    def after_step(self, agent: object, t: int) -> None:
        """Record an intruder's runway entry."""
        entry = self.pending.get(agent.id)
        if entry is None or agent.s < entry[0].s_in:
            return
        gate, owners = self.pending.pop(agent.id)
        x, y, _ = agent.plan.path.pose(agent.s)
        runway = ",".join(self.names[g] for g in sorted(gate.groups))
        self.events.append({"kind": "runway_incursion", "t": int(t), "agents": [int(agent.id), int(owners[0])],
                            "runway": runway, "x_m": round(float(x), 1), "y_m": round(float(y), 1)})

    def separation_events(self, truths: Sequence[object]) -> None:
        """Each first approach of an errant follower within ``AIRCRAFT_SEPARATION_M`` of a ground agent."""
        by_id = {tr.track_id: tr for tr in truths}
        for aid in self.errant:
            me = by_id.get(aid)
            if me is None:
                continue
            for other in truths:
                if other.track_id == aid:
                    continue
                t, ia, ib = np.intersect1d(me.t, other.t, return_indices=True)
                if len(t) == 0:
                    continue
                ground = me.on_ground[ia] & other.on_ground[ib] & (me.speed[ia] > 0.5)
                close = ground & (np.linalg.norm(me.xy[ia] - other.xy[ib], axis=1) < AIRCRAFT_SEPARATION_M)
                starts = np.flatnonzero(close & ~np.r_[False, close[:-1]])
                for k in starts:
                    x, y = me.xy[ia[k]]
                    self.events.append({"kind": "separation", "t": int(t[k]), "agents": [int(aid), int(other.track_id)],
                                        "runway": None, "x_m": round(float(x), 1), "y_m": round(float(y), 1)})


def write_events(root: Path, icao: str, events: Sequence[Dict], day_unix: int, hours: int) -> Path:
    """Append one airport-day's events inside its written hours to ``ROOT/injected_events/<icao>.jsonl``."""
    path = Path(root) / EVENTS_DIR / f"{icao.lower()}.jsonl"
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a", encoding="utf-8") as fh:
        for ev in sorted(events, key=lambda e: e["t"]):
            if 0 <= ev["t"] < hours * 3600:
                fh.write(json.dumps({**ev, "t": day_unix + ev["t"]}, sort_keys=True) + "\n")
    return path


def read_events(root: Path, icao: str) -> Optional[List[Dict]]:
    """The side file's events (``None`` when the root has none)."""
    path = Path(root) / EVENTS_DIR / f"{icao.lower()}.jsonl"
    if not path.is_file():
        return None
    out = []
    for line in path.read_text().splitlines():
        try:
            ev = json.loads(line)
        except ValueError:
            continue
        if isinstance(ev, dict) and isinstance(ev.get("t"), (int, float)) and math.isfinite(ev["t"]):
            out.append(ev)
    return out

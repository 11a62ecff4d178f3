"""Injected operational errors (``descent simulate --inject-errors P``) and the side file of the true events.

Without the option the simulator never creates an :class:`ErrorInjector`, draws nothing from its
stream and writes byte-identical output. With it (``--inject-errors P`` sets all three rates to ``P``:
``ErrorParams(P, P, missed_hold_p=P)``):

- *runway incursion, held then entered* (``cause: "held_then_entered"``): an aircraft or vehicle that
  has stopped at a crossing's hold line while the runway is in use in its way (below) proceeds anyway
  with probability ``incursion_p`` (it never takes the lock); the event is the second it enters the
  runway stretch, against the runway's user at its hold line. Such an entrant stands at the hold line
  before the event like traffic waiting for its clearance, so its track gives no early warning;
- *runway incursion, missed hold-short* (``cause: "missed_hold"``): an aircraft or vehicle taxiing
  towards a crossing's hold line never brakes for it, with probability ``missed_hold_p``. The draw is
  made once per gate, at the second the hold line would first limit the agent's speed (it would start
  braking for it), and only if the runway is in use in its way at that second (otherwise it is no
  opportunity, and nothing is drawn). The agent keeps its taxi speed profile
  (path and curvature caps, following the agent ahead) through the hold line onto the runway and
  never takes the lock, so the owner keeps going as well. The event is the second it enters the
  runway stretch, against the runway's user in its way then (else any other owner); if no other agent
  owns the runway by then, no event is written (counted as ``injected_missed_holds_no_owner``). If the draw says no, the agent brakes,
  stops and may still become a held-then-entered incursion (a separate draw). Only gates with role
  ``"crossing"`` (runway crossings of taxiing departures, taxiing-in arrivals and vehicles) are
  eligible: a ``"takeoff"`` gate's line-up and roll would need a lock-less take-off model, and a
  ``"landing"`` gate is reached airborne (no hold line);
- *in use in its way*: another agent owns a runway of the gate for a take-off or a landing (the lock of a
  ``"takeoff"`` or ``"landing"`` gate, not a taxiing crossing) and the rest of its run on that runway
  passes within ``IN_THE_WAY_M`` of the entrant's way across it (:func:`in_the_way`). The simulator's
  locks are coarser than a controller's clearances: a take-off owns every runway its roll crosses from
  its hold line, and one crossing excludes every other crossing of the runway, so an entry that ignores
  a lock often meets nobody (a crossing 1 km from the intersection that a departure's roll will pass, a
  crossing while another taxiing aircraft crosses elsewhere, a crossing behind a landing that has rolled
  past). Such an entry is an incorrect presence with no other aircraft in its way; drawing errors only
  in the way of a take-off or landing makes every injected incursion one that a runway safety logic
  exists to warn of;
- *closing on the one ahead*: each departure and arrival keeps only ``close_gap_m`` behind the agent it
  follows with probability ``close_follow_p``; each first approach within ``AIRCRAFT_SEPARATION_M`` of
  another ground agent is an event.

Every decision draws from the errors' own random stream (``STREAM_ERRORS``) only. A zero rate draws
nothing: ``missed_hold_p=0`` gives the tracks and events of the two older kinds exactly as before it
existed (the events then gained only their ``cause``).

Events go to ``ROOT/injected_events/<icao>.jsonl``: ``kind``, ``t`` (unix s), ``agents`` [errant, other],
``runway`` (incursions), ``cause`` (incursions, see above), ``decided_t`` (incursions: the unix second of the
draw that made the agent errant; before it the errant agent moves exactly as compliant traffic does, so
``t - decided_t`` is the longest warning that a predictor seeing only the past can give without also
alerting on the compliant agents in the same situation), ``x_m`` / ``y_m`` (metres north / east of the
reference point). :attr:`ErrorInjector.opportunities` counts the draws per cause (the held crossings of an
owned runway and the approaches to one), i.e. how often compliant traffic looks like the errant agents.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence

import numpy as np

from descent_pyg.core.errors import DescentInputError
from descent_pyg.maps.runway_zones import CROSSING_ZONE_M
from descent_pyg.sim.kinematics import estimate_time

# ICAO Annex 14 minimum distance between parallel taxiway centrelines for code C aircraft (44 m), rounded.
AIRCRAFT_SEPARATION_M = 45.0
EVENTS_DIR = "injected_events"
STREAM_ERRORS = 5
HELD_THEN_ENTERED, MISSED_HOLD = "held_then_entered", "missed_hold"
INCURSION_CAUSES = (HELD_THEN_ENTERED, MISSED_HOLD)
# How close a runway user's remaining run must pass the entrant's way across the runway for an entry to be in
# its way: the runway-to-holding-position distance (250 ft) that bounds the stretch of a crossed runway that a
# landing uses (maps/runway_zones.py); on the user's own runway every crossing of the centreline ahead is closer.
IN_THE_WAY_M = CROSSING_ZONE_M
OPERATION_ROLES = ("takeoff", "landing")
PASSED_SLACK_S = 2.0  # a user this close in time to the agent's way at the agent's entry is still in it


@dataclass(frozen=True)
class ErrorParams:
    """Rates of the injected errors (probabilities per opportunity) and the errant following gap (m)."""

    incursion_p: float = 0.0
    close_follow_p: float = 0.0
    close_gap_m: float = 12.0
    missed_hold_p: float = 0.0

    def __post_init__(self) -> None:
        for name in ("incursion_p", "close_follow_p", "missed_hold_p"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise DescentInputError(f"{name} must be a probability in [0, 1], got {value}", field=name)


@dataclass
class _Entry:
    """An errant agent on its way onto a runway: its gate, the cause, the other owners when it decided
    (a held-then-entered event names these; a missed hold-short names the owners at its entry)."""

    gate: object
    cause: str
    owners: List[int]
    decided_t: int


def _other_owners(gate: object, agent: object, locks: object) -> List[int]:
    """Ids of the agents other than ``agent`` owning a runway of ``gate``, sorted."""
    return sorted({locks.owner[g] for g in gate.groups if locks.owner[g] not in (None, agent.id)})


def in_the_way(agent: object, gate: object, user: object, runway: int) -> bool:
    """Does ``user``'s take-off or landing still run within ``IN_THE_WAY_M`` of ``agent``'s way across ``runway``,
    and not pass that place before the agent could reach the runway?

    ``gate``: the agent's gate holding ``runway``; ``user`` owns ``runway`` through one of its own gates. A user
    taxiing across the runway is never in the way (a controller may clear several crossings of one runway), and
    neither is the part of a run that lies behind the user already, or that it will have passed (unhindered
    drive times, :func:`~descent_pyg.sim.kinematics.estimate_time`, ``PASSED_SLACK_S`` of slack) by the time the
    agent, driving on without stopping, enters the runway: an entry behind a landing roll that has gone by.
    """
    own = next((g for g in user.plan.gates if runway in g.held and runway not in g.freed), None)
    if own is None or own.role not in OPERATION_ROLES:
        return False
    span = gate.spans.get(runway, (gate.s_in, gate.s_out))
    apath, upath = agent.plan.path, user.plan.path
    mine = apath.xy[(apath.s >= span[0]) & (apath.s <= span[1])]  # [M, 2] the agent's way across the runway
    lo, hi = own.spans.get(runway, (own.s_in, own.s_out))
    ahead = (upath.s >= max(lo, user.s)) & (upath.s <= hi)
    theirs = upath.xy[ahead]  # [K, 2] the rest of the user's run on it
    if len(mine) == 0 or len(theirs) == 0:
        return False
    gap = np.linalg.norm(mine[:, None, :] - theirs[None, :, :], axis=-1).min(0)  # [K] per user sample
    near = np.flatnonzero(gap <= IN_THE_WAY_M)
    if len(near) == 0:
        return False
    s_last = float(upath.s[ahead][near[-1]])  # the user's last place in the agent's way
    t_user = estimate_time(upath, user.s, s_last, user.v)
    t_agent = estimate_time(apath, agent.s, span[0], agent.v)
    return t_user + PASSED_SLACK_S >= t_agent


class ErrorInjector:
    """Decides the errors of one airport-day and records their events (times relative to the first hour).

    Args:
        params: the rates.
        rng: the errors' own random stream (the other streams are untouched).
        runway_names: names of the airfield's runways, by lock index.
    """

    def __init__(self, params: ErrorParams, rng: np.random.Generator, runway_names: Sequence[str]) -> None:
        self.p, self.rng, self.names = params, rng, list(runway_names)
        self.find_agent: Callable[[int], Optional[object]] = lambda agent_id: None  # set by the engine (attach)
        self.events: List[Dict] = []
        self.pending: Dict[int, _Entry] = {}  # agent id -> its runway entry to record
        self.errant: List[int] = []
        self.missed_no_owner = 0  # missed hold-shorts whose runway had no other owner at entry
        self.opportunities = {cause: 0 for cause in INCURSION_CAUSES}  # draws made per cause

    def attach(self, find_agent: Callable[[int], Optional[object]]) -> None:
        """Give the injector the engine's lookup of an active agent by id (``None`` when it has gone)."""
        self.find_agent = find_agent

    def users_in_the_way(self, gate: object, agent: object, locks: object) -> List[int]:
        """Ids of the agents owning a runway of ``gate`` whose take-off or landing is in ``agent``'s way, sorted."""
        out = set()
        for runway in gate.groups:
            owner = locks.owner[runway]
            if owner in (None, agent.id) or owner in out:
                continue
            user = self.find_agent(owner)
            if user is not None and in_the_way(agent, gate, user, runway):
                out.add(owner)
        return sorted(out)

    def assign(self, agent: object) -> None:
        """At spawn: maybe make a departure / arrival close on the one ahead."""
        if agent.plan is not None and agent.plan.kind in ("departure", "arrival") and self.rng.random() < self.p.close_follow_p:
            agent.follow_gap_m = self.p.close_gap_m
            self.errant.append(agent.id)

    def incursion(self, agent: object, gate: object, t: int, locks: object) -> bool:
        """At a crossing's hold line, after the hold time: proceed onto a runway in use in its way?

        Asked at every second of the wait; the first second at which a take-off or landing is in the agent's way
        draws, once per held crossing.
        """
        if gate.role != "crossing" or getattr(gate, "error_drawn", False) or locks.is_free(gate.groups, agent.id):
            return False
        users = self.users_in_the_way(gate, agent, locks)
        if not users:
            return False
        gate.error_drawn = True  # one draw per held crossing, not one per second of waiting
        self.opportunities[HELD_THEN_ENTERED] += 1
        if self.rng.random() >= self.p.incursion_p:
            return False
        self.pending[agent.id] = _Entry(gate, HELD_THEN_ENTERED, users, int(t))
        return True

    def missed_hold(self, agent: object, gate: object, t: int, locks: object) -> bool:
        """The crossing's hold line would start slowing the agent now: miss it while the runway is in use in its way?

        Called at every second the hold line limits the agent's speed; only the first call per gate
        counts (later seconds of the same approach are braking already), and it draws only when a take-off or
        landing owning a runway of the gate is in the agent's way.
        """
        if self.p.missed_hold_p <= 0.0 or gate.role != "crossing" or gate.miss_drawn:
            return False
        gate.miss_drawn = True
        users = [] if locks.is_free(gate.groups, agent.id) else self.users_in_the_way(gate, agent, locks)
        if not users:
            return False
        self.opportunities[MISSED_HOLD] += 1
        if self.rng.random() >= self.p.missed_hold_p:
            return False
        self.pending[agent.id] = _Entry(gate, MISSED_HOLD, users, int(t))
        return True

    def after_step(self, agent: object, t: int, locks: object) -> None:
        """Record an intruder's runway entry (a missed hold-short against the owner at entry, if any)."""
        entry = self.pending.get(agent.id)
        if entry is None or agent.s < entry.gate.s_in:
            return
        del self.pending[agent.id]
        owners = entry.owners
        if entry.cause == MISSED_HOLD:  # against the user in its way at entry, else any owner then
            owners = self.users_in_the_way(entry.gate, agent, locks) or _other_owners(entry.gate, agent, locks)
        if not owners:
            self.missed_no_owner += 1
            return
        x, y, _ = agent.plan.path.pose(agent.s)
        runway = ",".join(self.names[g] for g in sorted(entry.gate.groups))
        self.events.append({"kind": "runway_incursion", "t": int(t), "agents": [int(agent.id), int(owners[0])],
                            "runway": runway, "cause": entry.cause, "decided_t": entry.decided_t,
                            "x_m": round(float(x), 1), "y_m": round(float(y), 1)})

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
                times = {key: day_unix + ev[key] for key in ("t", "decided_t") if key in ev}
                fh.write(json.dumps({**ev, **times}, sort_keys=True) + "\n")
    return path


def read_events(root: Path, icao: str) -> Optional[List[Dict]]:
    """The side file's events (``None`` when the root has none; blank lines are skipped).

    Raises:
        DescentInputError: naming the file, the line and the field, for a line that is not a JSON object
            with a finite ``t`` (and, where present, a finite ``decided_t``): an event is never dropped silently.
    """
    path = Path(root) / EVENTS_DIR / f"{icao.lower()}.jsonl"
    if not path.is_file():
        return None
    out = []
    for row, line in enumerate(path.read_text().splitlines(), start=1):
        if not line.strip():
            continue
        try:
            ev = json.loads(line)
        except ValueError:
            raise DescentInputError("not a JSON line", file=path, row=row) from None
        if not isinstance(ev, dict):
            raise DescentInputError("not a JSON object", file=path, row=row)
        for key in ("t", "decided_t") if "decided_t" in ev else ("t",):  # decided_t: incursions only
            value = ev.get(key)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise DescentInputError(f"{key} must be a finite number of unix seconds, got {value!r}", file=path,
                                        row=row, field=key)
        out.append(ev)
    return out

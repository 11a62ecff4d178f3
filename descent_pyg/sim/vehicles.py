"""Agents and their phase machine.

Phases (:data:`PHASES`): parked, pushback, taxi, hold, lineup, takeoff roll, climb; approach, landing
roll, taxi-in; ground vehicle. An agent moves along its :class:`~descent_pyg.sim.routes.Plan`; each
second it picks the nearest pending constraint ahead (a stop, or the hold point of a gate it does not
own), drives towards it within its speed/acceleration/braking limits and the car-following limit, and
records its noise-free state.
"""

from __future__ import annotations

import math
from typing import List, Optional

from descent_pyg.sim.kinematics import speed_update, stop_speed_step
from descent_pyg.sim.locks import RunwayLocks
from descent_pyg.sim.routes import Plan

PHASES = ("parked", "pushback", "taxi", "hold", "lineup", "takeoff", "climb", "approach", "landing", "taxi_in", "vehicle")
P = {name: i for i, name in enumerate(PHASES)}
AIRBORNE_RELEASE_M = 15.0
GO_AROUND_M = 600.0
AT_STOP_M = 0.5
STOPPED_MPS = 0.05
GROUND_PLANS = ("arrival", "vehicle")
LANDING_CROSS_ROLE = "landing_cross"  # lock event role of a runway crossed during a landing roll
# An arrival locks its runway arrival_lock_lead_s (30 s) before touchdown but goes around only when it
# is still not free GO_AROUND_M (about 8 s) out: a late ground user may eat this much into its window.
ARRIVAL_SLACK_S = 15.0
LATE_START_S = 5.0  # a ground runway user this late for its slot also waits until it would not overlap an arrival
REBOOK_LATE_S = 20.0  # ... and this late it books a fresh window (first in line again, see RunwayLocks.rebook)


class Agent:
    """One track (``injector``: the engine's :class:`~descent_pyg.sim.errors.ErrorInjector` when errors are injected).

    Args:
        agent_id: Amelia ``ID``.
        type_code: reported Amelia Type (0, 1, 2).
        plan: movement plan, or ``None`` for an aircraft that stays parked.
        t_on: first second of the track; t_move: second the plan starts (pushback/approach/trip).
        t_off: last second of the track once the plan is over (or while parked).
        pose: ``(x, y, heading)`` while parked before/without a plan.
    """

    injector = None

    def __init__(self, agent_id: int, type_code: int, plan: Optional[Plan], t_on: int, t_move: int, t_off: int, pose: tuple) -> None:
        self.id, self.type_code, self.plan = agent_id, type_code, plan
        self.t_on, self.t_move, self.t_off = t_on, t_move, t_off
        self.pose = pose
        self.s = self.v = self.alt = 0.0
        self.done = plan is None
        self.finished_at: Optional[int] = None
        self.blocked_since: Optional[int] = None
        self.ignore_follow_until = -1
        self.rows: List[tuple] = []
        self.events: List[tuple] = []

    @property
    def moving_plan(self) -> bool:
        return self.plan is not None and not self.done

    def airborne(self) -> bool:
        return self.alt > 0.0

    def following_applies(self) -> bool:
        """Car-following applies on taxiways only (not past an owned hold line, not in the air).

        An agent that missed its hold-short (injected) owns nothing there and keeps following.
        """
        if not self.moving_plan or self.airborne():
            return False
        pl = self.plan
        if pl.kind == "arrival" and self.s < pl.s_exit:
            return False
        return not any(g.acquired and not g.released and not g.hold_missed and g.s_hold - 1.0 <= self.s <= g.s_out
                       for g in pl.gates)

    def _constraint(self) -> tuple:
        """``(s_stop, object)`` of the nearest pending stop/hold ahead (the path end for ground plans)."""
        best, obj = (self.plan.path.length if self.plan.kind in GROUND_PLANS else math.inf), None
        for st in self.plan.stops:
            if not st.done and st.s >= self.s - 1e-6 and st.s < best:
                best, obj = st.s, st
        for g in self.plan.gates:
            if not g.reserved and not g.acquired and g.s_hold >= self.s - 1e-6 and g.s_hold < best:
                best, obj = g.s_hold, g
            elif g.reserved and g.acquired:  # a landing roll never enters a crossed runway it does not own yet
                for r in g.groups - g.held:
                    if self.s - 1e-6 <= g.spans[r][0] < best:
                        best, obj = g.spans[r][0], None
        return best, obj

    def _wait_at(self, obj: object, t: int, locks: RunwayLocks) -> Optional[str]:
        obj.since = t if obj.since is None else obj.since
        if t - obj.since < obj.wait:
            return "wait"
        if hasattr(obj, "groups"):
            if self.injector is not None and not obj.acquired and self.injector.incursion(self, obj, t, locks):
                obj.acquired = True  # proceeds without the runway's lock: an injected incursion
                return None
            if obj.slot is None:
                obj.slot = locks.book(obj.windows, self.id, t)
            late = t > obj.slot + LATE_START_S  # the previous user overran: a late start must not delay an arrival
            if t < obj.slot or not locks.is_free(obj.groups, self.id) or (late and not locks.window_free(obj.windows, self.id, t, ARRIVAL_SLACK_S)):
                if t > obj.slot + REBOOK_LATE_S:
                    obj.slot = locks.rebook(obj.windows, self.id, t)
                return "wait"
            self._take(obj, obj.groups, obj.role, t, locks)
            obj.acquired = True
            return None
        obj.done = True
        return None

    def _missed_hold(self, obj: object, t: int, locks: RunwayLocks) -> bool:
        """The hold line of gate ``obj`` starts to slow the agent: does it (injected error) miss it?

        On a miss the gate counts as passed without its locks (``acquired`` and ``hold_missed``), so
        the agent drives on to its next constraint.
        """
        if self.injector is None or not hasattr(obj, "groups") or obj.acquired or obj.reserved:
            return False
        if not self.injector.missed_hold(self, obj, t, locks):
            return False
        obj.acquired = obj.hold_missed = True
        return True

    def _take(self, gate: object, groups: frozenset, role: str, t: int, locks: RunwayLocks) -> None:
        locks.acquire(groups, self.id)
        gate.held |= groups
        self.events.append((t, "acquire", role, tuple(sorted(groups))))

    def _runway_locks(self, t: int, locks: RunwayLocks) -> bool:
        """Release runways left behind; arrivals take their reserved locks. Returns False on a go-around."""
        pl = self.plan
        for g in pl.gates:
            climbed = pl.kind != "arrival" and self.alt > AIRBORNE_RELEASE_M and self.s > g.s_in
            if g.reserved and not self._landing_locks(g, t, locks):
                return False
            if g.acquired and not g.released:
                passed = frozenset(r for r in g.held - g.freed if climbed or self.s > g.clear_s(r) + 1.0)
                if passed:
                    locks.release(passed, self.id, t)
                    g.freed |= passed
                    g.released = g.freed == g.groups
                    self.events.append((t, "release", g.role, tuple(sorted(passed))))
        return True

    def _landing_locks(self, g: object, t: int, locks: RunwayLocks) -> bool:
        """The landing runway at the slot (False: go around); runways the roll crosses at their window start."""
        if not g.acquired:
            first = frozenset(r for r, (a, _) in g.windows.items() if a <= 0.0)
            if locks.is_free(first, self.id) and t >= g.slot - 1.0:
                self._take(g, first, g.role, t, locks)
                g.acquired = True
            return g.acquired or self.s < self.plan.s_td - GO_AROUND_M
        for r in sorted(g.groups - g.held):
            if t >= g.slot + g.windows[r][0] - 1.0 and locks.is_free(frozenset({r}), self.id):
                self._take(g, frozenset({r}), LANDING_CROSS_ROLE, t, locks)
        return True

    def step(self, t: int, dt: float, follow_limit: float, locks: RunwayLocks) -> Optional[str]:
        """Advance one step; returns ``"go_around"`` or ``"finished"`` when the plan ends, else ``None``."""
        pl = self.plan
        if not self._runway_locks(t, locks):
            return "go_around"
        s_stop, obj = self._constraint()
        waiting = None
        if obj is not None and s_stop - self.s < AT_STOP_M and self.v < STOPPED_MPS:
            waiting = self._wait_at(obj, t, locks)
            if waiting is None:
                s_stop, obj = self._constraint()
        v_lim, accel, brake = pl.path.limits(self.s)
        v_stop = stop_speed_step(s_stop - self.s, self.v, brake, dt)
        if waiting is None and v_stop < min(v_lim, follow_limit) and self._missed_hold(obj, t, locks):
            s_stop, obj = self._constraint()
            v_stop = stop_speed_step(s_stop - self.s, self.v, brake, dt)
        target = min(v_lim, v_stop, follow_limit) if waiting is None else 0.0
        v_new = speed_update(self.v, target, accel, brake, dt)
        s_new = min(self.s + 0.5 * (self.v + v_new) * dt, s_stop, pl.path.length)
        if s_new >= s_stop - 1e-9 and s_stop < math.inf:
            v_new = min(v_new, max(self.v - brake * dt, 0.0)) if s_stop - self.s > AT_STOP_M else 0.0
        self.s, self.v = s_new, v_new
        self._altitude(dt)
        self.record(t, waiting is not None)
        if self.s >= pl.path.length - 1e-6:
            self.done, self.finished_at = True, t
            return "finished"
        return None

    def _altitude(self, dt: float) -> None:
        pl = self.plan
        if pl.kind in ("departure", "go_around") and self.s >= pl.s_rot:
            self.alt += pl.climb_rate * dt
        elif pl.kind == "arrival":
            self.alt = max(0.0, (pl.s_td - self.s) * pl.glide_tan)

    def heading(self, t: int) -> float:
        """Current compass heading (rad); reversed during pushback, turning while stopped after it."""
        pl = self.plan
        x, y, h = pl.path.pose(self.s)
        if pl.kind == "departure" and pl.stops and not pl.stops[0].done:
            st = pl.stops[0]
            frac = 0.0 if st.since is None else min((t - st.since) / max(st.wait, 1.0), 1.0)
            h = h + math.pi * (1.0 - frac)
        return h

    def phase(self, waiting: bool) -> int:
        """Phase code of the current step."""
        pl = self.plan
        if pl.kind == "vehicle":
            return P["vehicle"]
        if waiting and any(not g.acquired and abs(g.s_hold - self.s) < 1.0 for g in pl.gates):
            return P["hold"]
        if pl.kind == "arrival":
            return P["approach"] if self.s < pl.s_td else (P["landing"] if self.s < pl.s_exit else P["taxi_in"])
        if self.alt > 0.0:
            return P["climb"]
        if self.s >= pl.s_lineup - 1e-6 and pl.kind == "departure":
            return P["lineup"] if self.v < STOPPED_MPS and not pl.stops[1].done else P["takeoff"]
        if pl.kind == "departure" and pl.stops and not pl.stops[0].done:
            return P["pushback"]
        dep_gate = pl.gates[-1] if pl.gates else None
        if dep_gate is not None and dep_gate.acquired and self.s >= dep_gate.s_hold - 1.0:
            return P["lineup"]
        return P["taxi"]

    def record(self, t: int, waiting: bool) -> None:
        x, y, _ = self.plan.path.pose(self.s)
        self.rows.append((t, x, y, self.alt, self.v, self.heading(t), self.phase(waiting)))

    def record_parked(self, t: int) -> None:
        """Record a stationary step at :attr:`pose`."""
        x, y, h = self.pose
        self.rows.append((t, x, y, 0.0, 0.0, h, P["parked"]))

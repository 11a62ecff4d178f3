"""The time-stepped world of one airport-day: spawning, stands, car-following, runway locks, truth.

Time ``t`` is integer seconds relative to the start of the first written hour (the warm-up is
negative). Car-following is vectorised over agents each step: an agent on a taxiway keeps
``follow_gap_m`` behind the nearest ground agent within ``follow_range_m`` inside a ±``follow_cone_deg``
cone along its direction of travel; when two agents see each other the lower id goes first. An agent
blocked longer than ``follow_timeout_s`` ignores following briefly to break deadlocks: behind anything
(``SimParams.breakout == "timeout"``, the default), or only where the chain of agents it follows leads
back to it, else after ``jam_timeout_s`` (``"deadlock"``: a queue waits behind its head).
"""

from __future__ import annotations

import logging
import math
from collections import Counter
from typing import Dict, List, Optional

import networkx as nx
import numpy as np

from descent_pyg.sim import routes
from descent_pyg.sim.errors import ErrorInjector
from descent_pyg.sim.kinematics import estimate_time, make_path, stop_speed_step
from descent_pyg.sim.locks import RunwayLocks
from descent_pyg.sim.params import FT, SimParams
from descent_pyg.sim.scheduler import Event, RunwayConfig
from descent_pyg.sim.sensor import Truth
from descent_pyg.sim.vehicles import P, Agent
from descent_pyg.sim.world import World

log = logging.getLogger(__name__)

MAX_ARRIVAL_DELAY_S = 1800.0
CLIMB_OUT_MARGIN_FT = 200.0
FOLLOW_BRAKE = 1.0
IGNORE_FOLLOW_S = 30
VEHICLE_START_TRIES = 5  # start nodes drawn until one has a destination reachable without crossing a runway


def follows_itself(leader: Dict[int, int], agent_id: int) -> bool:
    """Whether the chain of agents that ``agent_id`` follows (``leader``: agent id -> id of the agent it follows)
    leads back to it: a deadlock that car-following alone never resolves."""
    seen, k = set(), leader.get(agent_id)
    while k is not None and k not in seen:
        if k == agent_id:
            return True
        seen.add(k)
        k = leader.get(k)
    return False


class Engine:
    """Simulates one airport over a span of seconds.

    Args:
        world: static topology.
        params: behaviour constants.
        rng: the agents' random stream.
        configs: runway configuration per hour index (index 0 = the hour starting at t = 0).
        max_alt_ft: altitude at which climbing aircraft are removed (plus a margin).
        injector: injected operational errors (:mod:`descent_pyg.sim.errors`); ``None``: none.
    """

    def __init__(self, world: World, params: SimParams, rng: np.random.Generator, configs: Dict[int, RunwayConfig], max_alt_ft: float,
                 injector: Optional[ErrorInjector] = None) -> None:
        self.world, self.p, self.rng, self.configs = world, params, rng, configs
        self.injector = injector
        if injector is not None:
            injector.attach(self.find_agent)
        self.locks = RunwayLocks(world.n_groups)
        self.active: List[Agent] = []
        self.scheduled: List[Agent] = []
        self.static: List[Agent] = []
        self.finished: List[Agent] = []
        self.stand_busy: Dict[int, int] = {}
        self.leader: Dict[int, int] = {}  # this step's car-following: agent id -> id of the agent it follows
        self.next_id = 1
        self.counts: Counter = Counter()
        self.ceiling_m = (max_alt_ft + CLIMB_OUT_MARGIN_FT) * FT

    def find_agent(self, agent_id: int) -> Optional[Agent]:
        """The active agent of that id, or ``None``."""
        return next((a for a in self.active if a.id == agent_id), None)

    def config(self, t: int) -> RunwayConfig:
        return self.configs[max(min(t // 3600, max(self.configs)), min(self.configs))]

    def _free_stand(self, t: int) -> Optional[int]:
        free = [s for s in self.world.stands.tolist() if self.stand_busy.get(s, t - 1) < t]
        return int(free[self.rng.integers(len(free))]) if free else None

    def _new_id(self) -> int:
        self.next_id += 1
        return 100000 + 7 * self.next_id + int(self.rng.integers(7))

    def spawn(self, ev: Event, t: int) -> None:
        """Create the agent of one demand event (a delayed arrival waits in :attr:`scheduled`)."""
        if t >= 0:
            self.counts[f"{ev.kind}_demand"] += 1
        try:
            if ev.kind == "vehicle":
                self._spawn_vehicle(ev, t)
                return
            stand = self._free_stand(t)
            if stand is None:
                self.counts["skipped_no_stand"] += 1
                return
            if ev.kind == "parked":
                pose = (*self.world.stand_place(stand), self.world.stand_heading(stand))
                self.static.append(Agent(self._new_id(), ev.type_code, None, t, t, int(t + ev.dwell), pose))
                self.stand_busy[stand] = int(t + ev.dwell)
            elif ev.kind == "departure":
                self._spawn_departure(ev, t, stand)
            else:
                self._spawn_arrival(ev, t, stand)
        except nx.NetworkXNoPath:
            self.counts["skipped_no_route"] += 1

    def _spawn_departure(self, ev: Event, t: int, stand: int) -> None:
        rw_i, fwd = self.config(t).departure
        plan = routes.departure_plan(self.world, self.rng, stand, self.world.runways[rw_i], fwd)
        pose = (*self.world.stand_place(stand), self.world.stand_heading(stand))
        self.active.append(Agent(self._new_id(), ev.type_code, plan, t, int(t + ev.lead), -1, pose))
        self.stand_busy[stand] = int(t + ev.lead + 300)

    def _spawn_arrival(self, ev: Event, t: int, stand: int) -> None:
        """Book the arrival's runway window now (first come, first served); it appears once its slot allows."""
        rw_i, fwd = self.config(t).arrival
        plan = routes.arrival_plan(self.world, self.rng, self.world.runways[rw_i], fwd, stand)
        first = plan.gates[0]
        t_lock = t + estimate_time(plan.path, 0.0, plan.s_td, plan.path.v_lim[0]) - self.p.arrival_lock_lead_s
        first.windows = self._landing_windows(plan)
        delay = int(math.ceil(self.locks.earliest_window(first.windows, t_lock) - t_lock - 1e-9))
        if delay >= MAX_ARRIVAL_DELAY_S:
            self.counts["skipped_runway_busy"] += 1
            return
        self.counts["arrival_delayed"] += int(delay > 0)
        agent = Agent(self._new_id(), ev.type_code, plan, t + delay, t + delay, -1, (0.0, 0.0, 0.0))
        first.slot = t_lock + delay
        self.locks.reserve_windows(first.windows, agent.id, first.slot, priority=True)
        agent.v = float(plan.path.v_lim[0])  # on final approach at approach speed
        agent.dwell = ev.dwell
        agent.stand = stand
        self.scheduled.append(agent)
        self.stand_busy[stand] = 10**9

    def _landing_windows(self, plan: routes.Plan) -> Dict[int, tuple]:
        """Per-runway windows of a landing, in seconds from ``arrival_lock_lead_s`` before touchdown."""
        lead, v_td, out = self.p.arrival_lock_lead_s, plan.path.limits(plan.s_td)[0], {}
        for r, (s_enter, s_clear) in sorted(plan.gates[0].spans.items()):
            a = max(0.0, lead + estimate_time(plan.path, plan.s_td, max(s_enter, plan.s_td), v_td) - routes.GATE_MARGIN_S)
            out[r] = (a if s_enter > plan.s_td else 0.0, lead + routes.GATE_FACTOR * estimate_time(plan.path, plan.s_td, s_clear, v_td) + routes.GATE_MARGIN_S)
        return out

    def _spawn_vehicle(self, ev: Event, t: int) -> None:
        """A trip between taxiway nodes ``vehicle_trip_m`` apart, kept off the runways where the start allows."""
        nodes, comp = self.world.taxi_nodes, self.world.free_component
        lo, hi = self.p.vehicle_trip_m
        for _ in range(VEHICLE_START_TRIES):
            a = int(nodes[self.rng.integers(len(nodes))])
            dist = np.linalg.norm(self.world.xy[nodes] - self.world.xy[a], axis=1)
            in_range = (dist > lo) & (dist < hi)
            same_side = in_range & (comp[nodes] == comp[a])
            if same_side.any():
                break
        pool = nodes[same_side] if same_side.any() else nodes[in_range]
        if len(pool) == 0:
            self.counts["skipped_no_route"] += 1
            return
        plan = routes.vehicle_plan(self.world, self.rng, a, int(pool[self.rng.integers(len(pool))]))
        agent = Agent(self._new_id(), ev.type_code, plan, t, t, -1, (0.0, 0.0, 0.0))
        agent.dwell = ev.dwell
        self.active.append(agent)

    def _follow_limits(self, t: int, movers: List[Agent]) -> List[float]:
        p = self.p
        out = [math.inf] * len(movers)
        self.leader = {}
        obstacles = [a for a in movers if not a.airborne()]
        idx = [i for i, a in enumerate(movers) if a.following_applies() and a.ignore_follow_until < t]
        if not idx or len(obstacles) < 2:
            return out
        pos = np.array([a.plan.path.pose(a.s)[:2] for a in obstacles])
        ids = np.array([a.id for a in obstacles])
        me = [movers[i] for i in idx]
        ahead, dist = self._in_cone(me, pos)
        ahead &= ids[None] != np.array([a.id for a in me])[:, None]
        me_ids = {a.id: k for k, a in enumerate(me)}
        for k, a in enumerate(me):
            for j in np.flatnonzero(ahead[k]):
                back = me_ids.get(int(ids[j]))
                if back is not None and a.id < ids[j] and np.any(ahead[back] & (ids == a.id)):
                    ahead[k, j] = False
            if ahead[k].any():
                gap = getattr(a, "follow_gap_m", p.follow_gap_m)  # an injected close follower keeps less
                near = np.flatnonzero(ahead[k])[np.argmin(dist[k][ahead[k]])]
                self.leader[a.id] = int(ids[near])
                out[idx[k]] = stop_speed_step(float(dist[k, near]) - gap, a.v, FOLLOW_BRAKE, p.dt)
        return out

    def _in_cone(self, me: List[Agent], pos: np.ndarray) -> tuple:
        """Agents at ``pos [M, 2]`` inside each follower's cone (``[F, M]`` bool) and their distances ``[F, M]`` m."""
        p = self.p
        mp = np.array([a.plan.path.pose(a.s) for a in me])
        u = np.stack([np.cos(mp[:, 2]), np.sin(mp[:, 2])], -1)
        rel = pos[None] - mp[:, None, :2]
        fwd = (rel * u[:, None]).sum(-1)
        lat = np.abs(rel[..., 0] * u[:, None, 1] - rel[..., 1] * u[:, None, 0])
        dist = np.hypot(rel[..., 0], rel[..., 1])
        return (fwd > 1.0) & (lat < fwd * math.tan(math.radians(p.follow_cone_deg))) & (dist < p.follow_range_m), dist

    def step(self, t: int) -> None:
        """Advance every active agent by one second."""
        if self.scheduled:
            self.active.extend(a for a in self.scheduled if a.t_on <= t)
            self.scheduled = [a for a in self.scheduled if a.t_on > t]
        movers = [a for a in self.active if a.t_move <= t]
        limits = self._follow_limits(t, movers)
        for a, lim in zip(movers, limits):
            if self.injector is not None and a.injector is None:
                a.injector = self.injector
                self.injector.assign(a)
            result = a.step(t, self.p.dt, lim, self.locks)
            if self.injector is not None:
                self.injector.after_step(a, t, self.locks)
            self._blocked(a, t, lim)
            if result == "go_around":
                self._go_around(a)
            elif result == "finished" or a.alt > self.ceiling_m:
                self._finish(a, t)
        for a in self.active:
            if a.t_move > t:
                a.record_parked(t)
        self.active = [a for a in self.active if not a.done]
        if t % 600 == 0:
            self.locks.drop_past(t)

    def _blocked(self, a: Agent, t: int, lim: float) -> None:
        if a.v < 0.1 and lim < 0.5:
            a.blocked_since = t if a.blocked_since is None else a.blocked_since
            waited = t - a.blocked_since
            if waited > self.p.follow_timeout_s and (self.p.breakout == "timeout" or waited > self.p.jam_timeout_s
                                                      or follows_itself(self.leader, a.id)):
                a.ignore_follow_until, a.blocked_since = t + IGNORE_FOLLOW_S, None
                if t >= 0:
                    self.counts["follow_breakouts"] += 1
                    if self.p.breakout != "timeout" and waited > self.p.jam_timeout_s:
                        self.counts["jam_breakouts"] += 1
        else:
            a.blocked_since = None

    def _go_around(self, a: Agent) -> None:
        x, y, h = a.plan.path.pose(a.s)
        end = np.array([x, y]) + routes.BEYOND_M * np.array([math.cos(h), math.sin(h)])
        path = make_path(np.array([[x, y], end]), self.p.climb_speed_max, self.p.climb_accel, self.p.max_brake).finalize()
        plan = routes.Plan("go_around", path, s_rot=0.0, climb_rate=self.p.draw(self.rng, "climb_rate"))
        self.stand_busy.pop(getattr(a, "stand", -1), None)
        a.plan, a.s = plan, 0.0
        a.alt = max(a.alt, 1.0)
        self.counts["go_arounds"] += 1

    def _finish(self, a: Agent, t: int) -> None:
        a.done = True
        if a.plan.kind in ("arrival", "vehicle") and a.s >= a.plan.path.length - 1e-6:
            a.pose = a.plan.path.pose(a.s)
            a.t_off = int(t + a.dwell)
            if hasattr(a, "stand"):
                self.stand_busy[a.stand] = a.t_off
        else:
            a.t_off = t
        self.finished.append(a)

    def truths(self, t_end: int) -> List[Truth]:
        """Noise-free tracks of every agent seen up to second ``t_end`` (exclusive), by agent id."""
        out = []
        for a in sorted(self.static + self.finished + self.active + self.scheduled, key=lambda x: x.id):
            rows = list(a.rows)
            last = rows[-1][0] if rows else a.t_on - 1
            rows.extend((tt, a.pose[0], a.pose[1], 0.0, 0.0, a.pose[2], P["parked"]) for tt in range(last + 1, min(a.t_off + 1, t_end)))
            if len(rows) < 2:
                continue
            arr = np.array(rows, dtype=np.float64)
            tr = Truth(a.id, a.type_code, arr[:, 0].astype(np.int64), arr[:, 1:3], arr[:, 3], arr[:, 4], arr[:, 5], arr[:, 3] <= 0.0)
            tr.phase = arr[:, 6].astype(np.int64)
            tr.events = a.events
            tr.kind = a.plan.kind if a.plan is not None else "parked"
            out.append(tr)
        return out

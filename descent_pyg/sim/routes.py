"""Movement plans: a path along graph edges (or runway lines), speed caps, stops and runway gates.

Every ground route follows ``af.graph`` node positions, so ground positions lie on the edge
polylines. A *gate* protects each stretch of a path that lies on a runway (lock group): the agent
holds short at the last hold-line node within ``hold_search_m`` before entering (else at the last route
node at least ``hold_fallback_m`` before it), waits, and proceeds only once it owns the group's lock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence, Set, Tuple

import numpy as np

from descent_pyg.sim.kinematics import Path, curvature_cap, estimate_time, make_path
from descent_pyg.sim.params import SimParams
from descent_pyg.sim.world import HOLD_LINE_CODE, RunwayUse, World

BEYOND_M = 12000.0
GATE_MARGIN_S = 6.0
GATE_FACTOR = 1.1
LIFTOFF_CLEAR_M = 300.0


@dataclass
class Stop:
    """Unconditional stop at ``s`` for ``wait`` seconds (``kind``: push_turn, lineup, random)."""

    s: float
    wait: float
    kind: str
    since: Optional[float] = None
    done: bool = False


@dataclass
class Gate:
    """Runway stretch ``[s_in, s_out]`` touching runways (locks) ``groups``; hold at ``s_hold``.

    ``spans[r]`` is ``(s_enter, s_clear)``: arc positions just before the path enters runway ``r`` and
    just after it lies behind the agent (its lock is then released); ``windows[r]`` the seconds booked on
    runway ``r`` relative to the gate's slot; ``held`` / ``freed`` the runways acquired / released so far.
    ``miss_drawn`` / ``hold_missed``: an injected missed hold-short was decided / is under way
    (:meth:`~descent_pyg.sim.errors.ErrorInjector.missed_hold`; the agent passes without the locks).
    """

    s_hold: float
    s_in: float
    s_out: float
    groups: frozenset
    wait: float
    est: float
    reserved: bool = False
    role: str = "crossing"
    acquired: bool = False
    released: bool = False
    since: Optional[float] = None
    slot: Optional[float] = None
    spans: Dict[int, Tuple[float, float]] = field(default_factory=dict)
    windows: Dict[int, Tuple[float, float]] = field(default_factory=dict)
    freed: Set[int] = field(default_factory=set)
    held: Set[int] = field(default_factory=set)
    miss_drawn: bool = False
    hold_missed: bool = False

    def set_windows(self, path: Path, s_from: float, lead: float, cap: float) -> None:
        """Per-runway booking windows ``(0, b)`` in seconds from leaving ``s_from``.

        A ground user owns every runway of its gate from the hold line (:meth:`Agent._wait_at` acquires
        them together), so each window starts at 0; ``b``: ``lead`` plus the predicted time until the
        runway is passed (``GATE_FACTOR`` slack, plus ``GATE_MARGIN_S``), at most ``cap``. (Windows that
        began only at the predicted entry let a landing roll book a crossed runway that a waiting
        departure already owned; the roll then stopped on its runway and the next arrival went around.)
        """
        self.windows = {}
        for r, (_, s_clear) in sorted(self.spans.items()):
            b = min(cap, lead + GATE_FACTOR * estimate_time(path, s_from, s_clear) + GATE_MARGIN_S)
            self.windows[r] = (0.0, max(b, GATE_MARGIN_S))

    def clear_s(self, r: int) -> float:
        """Arc position after which runway ``r`` lies behind the agent."""
        return self.spans[r][1] if r in self.spans else self.s_out


@dataclass
class Plan:
    """A movement: path plus the events along it (arc positions in metres)."""

    kind: str
    path: Path
    stops: List[Stop] = field(default_factory=list)
    gates: List[Gate] = field(default_factory=list)
    s_push: float = 0.0
    s_lineup: float = math.inf
    s_rot: float = math.inf
    s_td: float = -math.inf
    s_exit: float = math.inf
    climb_rate: float = 0.0
    glide_tan: float = 0.0


def _node_arc(pts: np.ndarray) -> np.ndarray:
    d = np.diff(pts, axis=0)
    return np.concatenate([[0.0], np.cumsum(np.hypot(d[:, 0], d[:, 1]))])


def runway_intervals(world: World, path: Path, lab: np.ndarray) -> List[list]:
    """Stretches ``[s_in, s_out, runway ids]`` of ``path`` on runways, merged when closer than ``interval_merge_m``.

    Shapes:
        lab ``[K, R]``: :meth:`World.runway_labels` of ``path.xy``.
    """
    out: List[list] = []
    on = np.flatnonzero(lab.any(1))
    if len(on) == 0:
        return out
    breaks = np.flatnonzero(np.diff(on) > 1)
    for a, b in zip(np.r_[0, breaks + 1], np.r_[breaks, len(on) - 1]):
        i, j = on[a], on[b]
        s_in, s_out = path.s[max(i - 1, 0)], path.s[min(j + 1, len(path.s) - 1)]
        groups = set(np.flatnonzero(lab[i : j + 1].any(0)).tolist())
        if out and s_in - out[-1][1] < world.params.interval_merge_m:
            out[-1][1], out[-1][2] = s_out, out[-1][2] | groups
        else:
            out.append([s_in, s_out, groups])
    return out


def build_gates(world: World, path: Path, nodes: Sequence[int], node_s: np.ndarray, rng: np.random.Generator,
                last_wait: str, reserve_first: bool = False, landing: Optional[Tuple[int, float]] = None) -> List[Gate]:
    """One gate per runway stretch of ``path``; the last gets the ``last_wait`` hold-time range.

    ``landing``: ``(runway, s_td)`` of an arrival; before touchdown the aircraft is airborne, so runways
    it overflies on the approach other than its landing runway get no gate (else it would "hold short"
    in the air, and its landing runway would be gated as a crossing).
    """
    p = world.params
    lab = world.runway_labels(path.xy)
    if landing is not None:
        lab[path.s < landing[1]] &= np.arange(lab.shape[1]) == landing[0]
    intervals = runway_intervals(world, path, lab)
    node_type = np.array([world.node_type[n] if n >= 0 else 0 for n in nodes], dtype=np.int64)
    gates: List[Gate] = []
    for k, (s_in, s_out, groups) in enumerate(intervals):
        floor = gates[-1].s_out + 5.0 if gates else 0.0
        if reserve_first and k == 0:
            gates.append(Gate(0.0, s_in, s_out, frozenset(groups), 0.0, 0.0, reserved=True, role="landing"))
            continue
        near = (node_s < s_in - 1.0) & (node_s >= s_in - p.hold_search_m) & (node_s >= floor)
        holds = np.flatnonzero(near & (node_type == HOLD_LINE_CODE))
        back = np.flatnonzero((node_s <= s_in - p.hold_fallback_m) & (node_s >= floor))
        s_hold = node_s[holds[-1]] if len(holds) else (node_s[back[-1]] if len(back) else max(floor, s_in - p.hold_fallback_m))
        if s_hold >= s_in - 1.0 and gates:
            gates[-1].s_out, gates[-1].groups = s_out, gates[-1].groups | frozenset(groups)
            continue
        wait = p.draw(rng, last_wait if k == len(intervals) - 1 else "hold_wait_cross")
        est = GATE_FACTOR * estimate_time(path, s_hold, s_out) + GATE_MARGIN_S + (p.lineup_wait[1] if last_wait == "hold_wait_dep" else 0.0)
        gates.append(Gate(float(max(s_hold, 0.0)), s_in, s_out, frozenset(groups), wait, est))
    for g in gates:
        g.spans = _runway_spans(path, lab, g)
        if not g.reserved:
            g.set_windows(path, g.s_hold, p.lineup_wait[1] if last_wait == "hold_wait_dep" else 0.0, g.est)
    return gates


def _runway_spans(path: Path, lab: np.ndarray, gate: Gate) -> Dict[int, Tuple[float, float]]:
    """``{runway: (s one sample before the gate's first point on it, s one sample past its last)}``."""
    inside = (path.s >= gate.s_in) & (path.s <= gate.s_out)
    out = {}
    for r in sorted(gate.groups):
        on = np.flatnonzero(inside & lab[:, r])
        if len(on):
            out[r] = (float(path.s[max(on[0] - 1, 0)]), float(min(path.s[min(on[-1] + 1, len(path.s) - 1)], gate.s_out)))
        else:
            out[r] = (gate.s_in, gate.s_out)
    return out


def _taxi_caps(world: World, path: Path, speed: float) -> None:
    p = world.params
    path.v_cap = np.minimum(np.minimum(path.v_cap, speed), curvature_cap(path, p.lat_accel, p.turn_window_m, p.min_turn_speed))


def _random_stop(plan: Plan, rng: np.random.Generator, lo: float, hi: float, params: SimParams) -> None:
    if hi - lo > 100.0 and rng.random() < params.stop_prob:
        plan.stops.append(Stop(float(rng.uniform(lo, hi)), params.draw(rng, "stop_wait"), "random"))


def departure_plan(world: World, rng: np.random.Generator, stand: int, rw: RunwayUse, forward: bool) -> Plan:
    """Stand -> pushback -> taxi -> hold -> line up -> takeoff roll -> climb along the extended line."""
    p = world.params
    entry, t_entry = world.entry_node(rw, forward)
    nodes = world.route(stand, entry)
    far = rw.point(rw.length + BEYOND_M if forward else -BEYOND_M)
    lead_in = world.stand_lead_in(stand)  # a stand beside its node: pushed back onto the node first
    pts = np.concatenate([lead_in, world.xy[nodes], far[None]])
    node_s = _node_arc(np.concatenate([lead_in, world.xy[nodes]]))[len(lead_in):]
    s_entry = float(node_s[-1])
    path = make_path(pts, p.climb_speed_max, p.draw(rng, "taxi_accel"), p.draw(rng, "taxi_brake"))
    taxi = path.s <= s_entry
    path.v_cap[taxi] = np.minimum(path.v_cap[taxi], p.draw(rng, "taxi_speed"))
    path.v_cap = np.minimum(path.v_cap, curvature_cap(path, p.lat_accel, p.turn_window_m, p.min_turn_speed))
    s_push = min(p.draw(rng, "pushback_len"), 0.5 * s_entry)
    plan = Plan("departure", path, s_push=max(s_push, float(node_s[0])) if len(lead_in) else s_push)
    path.v_cap[path.s <= plan.s_push] = p.pushback_speed
    plan.s_lineup = min(s_entry + p.lineup_len_m, path.length)
    v_rot, a_to = p.draw(rng, "rotate_speed"), p.draw(rng, "takeoff_accel")
    plan.s_rot = plan.s_lineup + v_rot**2 / (2.0 * a_to)
    path.a_max[path.s >= plan.s_lineup] = a_to
    path.a_max[path.s >= plan.s_rot] = p.climb_accel
    plan.climb_rate = p.draw(rng, "climb_rate")
    path.finalize()
    plan.stops = [Stop(plan.s_push, p.turn_in_place_s, "push_turn"), Stop(plan.s_lineup, p.draw(rng, "lineup_wait"), "lineup")]
    _random_stop(plan, rng, plan.s_push + 50.0, s_entry - p.hold_search_m - 100.0, p)
    plan.gates = build_gates(world, path, nodes, node_s, rng, "hold_wait_dep")
    plan.gates = _takeoff_gate(plan, plan.stops[1].wait)  # the drawn line-up wait: no idle booked runway time
    return plan


def _takeoff_gate(plan: Plan, lineup_wait: float) -> List[Gate]:
    """Make the gate holding the line-up point the ``takeoff`` gate; fold in what the roll touches later.

    Runways the path touches only after lift-off (plus ``LIFTOFF_CLEAR_M``) need no gate (the aircraft
    is airborne); any touched before that is part of the take-off roll and is owned from the hold line.
    """
    path, gates = plan.path, plan.gates
    k = next((i for i, g in enumerate(gates) if g.s_in <= plan.s_lineup <= g.s_out), None)
    if k is None:
        return gates
    g, s_free = gates[k], plan.s_rot + LIFTOFF_CLEAR_M
    for later in gates[k + 1 :]:
        if later.s_in < s_free:
            g.groups, g.s_out = g.groups | later.groups, max(g.s_out, later.s_out)
            g.spans = {**later.spans, **g.spans}
    g.role = "takeoff"  # the locks are released at lift-off + AIRBORNE_RELEASE_M at the latest
    s_free = min(g.s_out, s_free)
    g.est = GATE_FACTOR * estimate_time(path, g.s_hold, s_free) + GATE_MARGIN_S + lineup_wait
    g.spans = {r: (min(a, s_free), min(b, s_free)) for r, (a, b) in g.spans.items()}
    g.set_windows(path, g.s_hold, lineup_wait, g.est)
    return gates[: k + 1]


def arrival_plan(world: World, rng: np.random.Generator, rw: RunwayUse, forward: bool, stand: int) -> Plan:
    """Final approach (3°) -> touchdown -> braking roll -> exit -> taxi to ``stand``."""
    p = world.params
    sign = 1.0 if forward else -1.0
    t_thr = rw.paved[0] if forward else rw.paved[1]
    t_td = t_thr + sign * p.draw(rng, "touchdown_m")
    v_app, b_land, v_exit = p.draw(rng, "approach_speed"), p.draw(rng, "landing_brake"), p.draw(rng, "exit_speed")
    glide_tan = math.tan(math.radians(p.glide_deg))
    dist = p.draw(rng, "approach_alt_ft") * 0.3048 / glide_tan
    exits = world.exit_nodes(rw, forward, t_td + sign * (v_app**2 - v_exit**2) / (2.0 * b_land))
    exits = exits or world.exit_nodes(rw, forward, t_td)
    exits = exits or world.exit_nodes(rw, not forward, t_td)
    exit_node, t_exit = exits[0]
    nodes = world.route(exit_node, stand)
    head = np.stack([rw.point(t_td - sign * dist)])
    pts = np.concatenate([head, world.xy[nodes], world.stand_lead_in(stand)])
    path = make_path(pts, v_app, p.draw(rng, "taxi_accel"), b_land)
    s_td, s_exit = dist, dist + abs(t_exit - t_td)
    node_s = s_exit + _node_arc(world.xy[nodes])
    roll = (path.s >= s_td) & (path.s <= s_exit)
    path.v_cap[roll] = np.sqrt(np.maximum(v_app**2 - 2.0 * b_land * (path.s[roll] - s_td), v_exit**2))
    taxi = path.s > s_exit
    path.v_cap[taxi] = p.draw(rng, "taxi_speed")
    path.b_max[path.s > s_exit + 50.0] = p.draw(rng, "taxi_brake")
    path.v_cap = np.minimum(path.v_cap, curvature_cap(path, p.lat_accel, p.turn_window_m, p.min_turn_speed))
    path.v_cap[-1] = 0.0
    path.finalize()
    plan = Plan("arrival", path, s_td=s_td, s_exit=s_exit, glide_tan=glide_tan)
    _random_stop(plan, rng, s_exit + 200.0, path.length - 150.0, p)
    plan.gates = build_gates(world, path, [-1] + list(nodes), np.r_[0.0, node_s], rng, "hold_wait_cross", reserve_first=True,
                             landing=(rw.index, s_td))
    return plan


def vehicle_plan(world: World, rng: np.random.Generator, a: int, b: int) -> Plan:
    """Ground vehicle trip between two taxiway nodes."""
    p = world.params
    nodes = world.route(a, b)
    path = make_path(world.xy[nodes], p.draw(rng, "vehicle_speed"), p.vehicle_accel, p.vehicle_brake)
    _taxi_caps(world, path, float(path.v_cap[0]))
    path.v_cap[-1] = 0.0
    path.finalize()
    plan = Plan("vehicle", path)
    _random_stop(plan, rng, 50.0, path.length - 50.0, p)
    plan.gates = build_gates(world, path, nodes, _node_arc(world.xy[nodes]), rng, "hold_wait_cross")
    return plan

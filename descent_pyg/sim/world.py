"""Airfield-derived topology the simulator needs: runway usage, lock groups, stands, routing weights.

Runway lines from :mod:`descent_pyg.maps.airfield` include AmeliaMaps' 1609 m extension past both real
ends; the paved runway is the middle part (:func:`~descent_pyg.maps.runway_zones.paved_extent`: 1609 m in from each end, kept to the middle half of
lines shorter than that). A ground point is *on* a runway when it is within ``runway_half_width_m`` of
the paved centreline. Runways whose paved parts cross or touch (within ``runway_group_tol_m``) share
one *crossing set* (used only to prefer parallel operations). Each runway has its own lock: an agent
may enter a stretch of path that touches runways ``R`` only while it owns every lock in ``R`` (so a
roll through an intersection owns both runways), hence at most one aircraft per runway.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Dict, List, Optional, Tuple

import networkx as nx
import numpy as np
from scipy.spatial import cKDTree

from descent_pyg.core import keys
from descent_pyg.core.geometry import point_segment_distance
from descent_pyg.maps.runway_zones import paved_extent
from descent_pyg.sim.kinematics import densify
from descent_pyg.sim.params import SimParams

log = logging.getLogger(__name__)

RUNWAY_PENALTY = 50.0
# Routing cost (m) of each runway entry or exit a taxi route makes: with it, routes go round a runway end
# or use a perimeter taxiway when that is less than about 2 x 600 m longer than crossing (fewer crossings,
# fewer hold-short waits; ATC prefers such routes too).
CROSSING_COST_M = 600.0
EDGE_SAMPLE_M = 10.0
HOLD_LINE_CODE = 1
TAXIWAY_CODE = 4
STAND_TARGET = 120
STAND_SPACING_M = 60.0
MIN_STANDS = 20
STAND_RELAX = (1.0, 0.67, 0.5, 0.33)  # shares of stand_min_runway_dist_m tried in turn
# A stand beside its node (``stand_offset_m`` > 0) keeps this far from every lane of the map but its own lead-in:
# over the 45 m aircraft separation minimum, so traffic passing it keeps its separation from the parked aircraft.
STAND_CLEARANCE_M = 50.0
LANE_SAMPLE_M = 5.0


@dataclass
class RunwayUse:
    """One runway line and how the simulator uses it.

    Attributes:
        index: position in ``af.runways``.
        name: designator (best effort, from the maps layer).
        line_a, line_b: ``[2]`` ends of the (extended) line, metres.
        direction: ``[2]`` unit vector a -> b.
        length: line length (m).
        paved: ``(t_a, t_b)`` arc positions of the paved ends measured from ``line_a``.
        nodes: ``[n]`` node ids along the line; ``node_t``: their arc positions.
        side_nodes: bool ``[n]``, node has a non-runway neighbour (an entry/exit).
        group: crossing set id (runways that cross or touch share one).
    """

    index: int
    name: str
    line_a: np.ndarray
    line_b: np.ndarray
    direction: np.ndarray
    length: float
    paved: tuple
    nodes: np.ndarray
    node_t: np.ndarray
    side_nodes: np.ndarray
    group: int = -1

    def paved_xy(self) -> np.ndarray:
        """``[2, 2]`` paved end points (a side, b side)."""
        return np.stack([self.line_a + self.direction * t for t in self.paved])

    def point(self, t: float) -> np.ndarray:
        """Point at arc position ``t`` from ``line_a`` (may lie beyond the line)."""
        return self.line_a + self.direction * t


class World:
    """Static topology for one airport.

    Args:
        airfield: :class:`descent_pyg.maps.airfield.Airfield`.
        params: simulator constants.
    """

    def __init__(self, airfield: object, params: SimParams) -> None:
        self.af = airfield
        self.params = params
        self.xy = np.asarray(airfield.node_xy, dtype=np.float64)
        self.node_type = np.asarray(airfield.node_type)
        self.graph = airfield.graph
        self.runways = [self._runway_use(i, rw) for i, rw in enumerate(airfield.runways)]
        self.n_groups = len(self.runways)
        self.n_crossing_sets = self._assign_groups()
        self.route_graph = self._routing_graph()
        ap = airfield.airport
        self.in_fence = np.asarray(ap.inside_fence(*ap.frame.metric_to_latlon(self.xy)), dtype=bool)  # [N] node visible
        self._lanes = self._lane_samples() if params.stand_offset_m > 0 else None
        self._stand_xy: Dict[int, np.ndarray] = {}  # stand node -> where its aircraft parks
        self.stands = self._find_stands()
        taxi = [n for n in self.graph.nodes if self.node_type[n] == TAXIWAY_CODE and self.in_fence[n]]
        self.taxi_nodes = np.array(sorted(n for n in taxi if self.runway_distance(self.xy[n:n + 1])[0] > 2 * params.runway_half_width_m))
        log.info("world %s: %d runways (%d crossing sets), %d stands", airfield.airport.icao, len(self.runways), self.n_crossing_sets, len(self.stands))

    def _runway_use(self, index: int, rw: object) -> RunwayUse:
        nodes = np.asarray(rw.node_path, dtype=np.int64)
        pts = self.xy[nodes]
        a, b = pts[0], pts[-1]
        length = float(np.linalg.norm(b - a))
        direction = (b - a) / max(length, 1e-9)
        t_a, t_b = paved_extent(length)
        node_t = (pts - a) @ direction
        side = np.array([any(self.graph.edges[n, m].get("seg_type", 0) != keys.RUNWAY for m in self.graph.neighbors(n)) for n in nodes.tolist()])
        return RunwayUse(index, str(getattr(rw, "name", index)), a, b, direction, length, (t_a, t_b), nodes, node_t, side)

    def _assign_groups(self) -> int:
        g = nx.Graph()
        g.add_nodes_from(range(len(self.runways)))
        self.touching = np.eye(len(self.runways), dtype=bool)
        tol = self.params.runway_group_tol_m
        for i, ri in enumerate(self.runways):
            pi = ri.paved_xy()
            samples = pi[0] + np.linspace(0.0, 1.0, 200)[:, None] * (pi[1] - pi[0])
            for j in range(i + 1, len(self.runways)):
                pj = self.runways[j].paved_xy()
                if point_segment_distance(samples, pj[0], pj[1]).min() < tol:
                    g.add_edge(i, j)
                    self.touching[i, j] = self.touching[j, i] = True
        for gid, comp in enumerate(sorted(nx.connected_components(g), key=min)):
            for i in comp:
                self.runways[i].group = gid
        return gid + 1 if self.runways else 0

    def _routing_graph(self) -> nx.Graph:
        """Edge weights: length (×``RUNWAY_PENALTY`` along runways) plus ``CROSSING_COST_M`` per runway entry/exit.

        Also fills :attr:`free_component`: the component id of each node in the graph without runway
        edges or edges onto a runway (``-1`` for nodes on a runway), so trips can stay off runways.
        """
        rg = nx.Graph()
        rg.add_nodes_from(self.graph.nodes)
        edges = list(self.graph.edges(data=True))
        crossings = self._edge_runway_boundaries([(u, v) for u, v, _ in edges])
        free = nx.Graph()
        for (u, v, d), n_cross in zip(edges, crossings.tolist()):
            on_runway = d.get("seg_type", 0) == keys.RUNWAY
            w = float(d["length"]) * (RUNWAY_PENALTY if on_runway else 1.0)
            rg.add_edge(u, v, w=w + CROSSING_COST_M * n_cross)
            if n_cross == 0 and not on_runway:
                free.add_edge(u, v)
        self.free_component = np.full(len(self.xy), -1, dtype=np.int64)  # [N] runway-free area of each node
        for cid, comp in enumerate(sorted(nx.connected_components(free), key=min)):
            self.free_component[sorted(comp)] = cid
        return rg

    def _edge_runway_boundaries(self, edges: List[tuple]) -> np.ndarray:
        """``[E]`` runway boundaries each edge crosses: 1 with one end on a runway, 2 over one with neither end on it, else 0."""
        if not edges or not self.runways:
            return np.zeros(len(edges), dtype=np.int64)
        uv = np.asarray(edges, dtype=np.int64)
        half = self.params.runway_half_width_m
        on_end = self.runway_distance(self.xy[uv.reshape(-1)]).reshape(-1, 2) < half  # [E, 2]
        seg_len = np.linalg.norm(self.xy[uv[:, 1]] - self.xy[uv[:, 0]], axis=1)
        n_samp = np.maximum(np.ceil(seg_len / EDGE_SAMPLE_M).astype(np.int64), 1) + 1
        edge_of = np.repeat(np.arange(len(uv)), n_samp)
        frac = (np.arange(len(edge_of)) - np.repeat(np.cumsum(n_samp) - n_samp, n_samp)) / np.repeat(n_samp - 1, n_samp)
        pts = self.xy[uv[edge_of, 0]] + frac[:, None] * (self.xy[uv[edge_of, 1]] - self.xy[uv[edge_of, 0]])
        touches = np.bincount(edge_of, weights=self.runway_distance(pts) < half, minlength=len(uv)) > 0
        n_on = on_end.sum(1)
        return np.where(n_on == 1, 1, np.where((n_on == 0) & touches, 2, 0))

    def runway_distance(self, pts: np.ndarray) -> np.ndarray:
        """``[K]`` distance (m) from points ``[K, 2]`` to the nearest paved runway centreline."""
        out = np.full(len(pts), np.inf)
        for rw in self.runways:
            pv = rw.paved_xy()
            out = np.minimum(out, point_segment_distance(pts, pv[0], pv[1]))
        return out

    def runway_labels(self, pts: np.ndarray) -> np.ndarray:
        """``[K, R]`` bool: point k lies on (paved) runway r; intersections are on several."""
        lab = np.zeros((len(pts), len(self.runways)), dtype=bool)
        for rw in self.runways:
            pv = rw.paved_xy()
            lab[:, rw.index] = point_segment_distance(pts, pv[0], pv[1]) < self.params.runway_half_width_m
        return lab

    def _find_stands(self) -> np.ndarray:
        """Dead-end taxiway nodes inside the geofence and away from the runways, topped up with spaced apron-like taxiway nodes.

        The shipped maps have few dead ends (3-97), so up to ``STAND_TARGET`` stands are completed with
        degree-2 taxiway nodes at least ``stand_min_runway_dist_m`` from every paved runway and
        ``STAND_SPACING_M`` from each other, farthest from the runways first. Stands outside the fence
        would be invisible (their rows are removed), so only nodes inside it count; where that leaves
        fewer than ``MIN_STANDS`` (compact fields such as KDCA), the runway distance is relaxed in steps.
        """
        p = self.params
        taxi = np.array([n for n in self.graph.nodes if self.node_type[n] == TAXIWAY_CODE and self.in_fence[n]], dtype=np.int64)
        if len(taxi) == 0:
            return taxi
        rdist = self.runway_distance(self.xy[taxi])
        line_d = np.full(len(taxi), np.inf)
        for rw in self.runways:
            line_d = np.minimum(line_d, point_segment_distance(self.xy[taxi], rw.line_a, rw.line_b))
        deg = np.array([self.graph.degree(n) for n in taxi.tolist()])
        for frac in STAND_RELAX:
            chosen = self._stands_at(taxi, rdist, deg, (rdist > frac * p.stand_min_runway_dist_m) & (line_d > p.runway_half_width_m * 2))
            if len(chosen) >= MIN_STANDS:
                break
        log.info("%s: %d stands at >= %.0f m from runways", self.af.airport.icao, len(chosen), frac * p.stand_min_runway_dist_m)
        return chosen

    def _stands_at(self, taxi: np.ndarray, rdist: np.ndarray, deg: np.ndarray, ok: np.ndarray) -> np.ndarray:
        places: Dict[int, np.ndarray] = {}
        for n in taxi[ok & (deg == 1)].tolist():
            place = self._place(n)
            if place is not None and self._lead_ins_clear(places, n, place):
                places[n] = place
        for k in np.argsort(-rdist, kind="stable").tolist():
            if len(places) >= STAND_TARGET:
                break
            if not (ok[k] and deg[k] == 2):
                continue
            place = self._place(int(taxi[k]))
            if place is None or (places and np.min(np.linalg.norm(np.stack(list(places.values())) - place, axis=1)) < STAND_SPACING_M):
                continue
            if not self._lead_ins_clear(places, int(taxi[k]), place):
                continue
            places[int(taxi[k])] = place
        self._stand_xy = places
        return np.array(sorted(places), dtype=np.int64)

    def _lane_samples(self) -> Tuple[cKDTree, np.ndarray]:
        """Points every ``LANE_SAMPLE_M`` along every edge of the map, in a k-d tree, and their edges' end nodes ``[P, 2]``."""
        pts = [densify(self.xy[[u, v]], LANE_SAMPLE_M) for u, v in self.graph.edges()]
        ends = [np.tile([u, v], (len(q), 1)) for (u, v), q in zip(self.graph.edges(), pts)]
        return cKDTree(np.concatenate(pts)), np.concatenate(ends)

    def _place(self, node: int) -> Optional[np.ndarray]:
        """Where a stand at ``node`` parks its aircraft, or ``None`` where it cannot keep clear of the lanes.

        ``stand_offset_m`` 0: on the node. Otherwise a dead end parks on its node when every lane but the node's
        own edges is ``STAND_CLEARANCE_M`` away, else (and at a through node) ``stand_offset_m`` to one side of
        the taxiway, the side farther from the runways first, when every lane is that far away.
        """
        xy = self.xy[node]
        if self._lanes is None:
            return xy
        tree, ends = self._lanes
        if self.graph.degree(node) == 1:
            near = tree.query_ball_point(xy, STAND_CLEARANCE_M)
            if all(node in ends[i] for i in near):
                return xy
        nbs = sorted(self.graph.neighbors(node))
        way = self.xy[nbs[-1]] - self.xy[nbs[0]] if len(nbs) > 1 else xy - self.xy[nbs[0]]
        normal = np.array([-way[1], way[0]]) / max(float(np.linalg.norm(way)), 1e-9)
        sides = [xy + self.params.stand_offset_m * normal, xy - self.params.stand_offset_m * normal]
        sides.sort(key=lambda q: -float(self.runway_distance(q[None])[0]))
        ap = self.af.airport
        for q in sides:
            if not tree.query_ball_point(q, STAND_CLEARANCE_M) and bool(ap.inside_fence(*ap.frame.metric_to_latlon(q[None]))[0]):
                return q
        return None

    def _lead_ins_clear(self, places: Dict[int, np.ndarray], node: int, place: np.ndarray) -> bool:
        """Whether a new stand's lead-in (its node to ``place``) keeps ``STAND_CLEARANCE_M`` from the stands in
        ``places`` and theirs from it (a lead-in is no lane of the map; only its own stand's traffic uses it)."""
        if self._lanes is None or not places:
            return True
        nodes = np.array(list(places), dtype=np.int64)
        others = np.stack(list(places.values()))
        mine = point_segment_distance(others, self.xy[node], place)
        theirs = np.array([point_segment_distance(place[None], self.xy[n], q)[0] for n, q in zip(nodes.tolist(), others)])
        return bool(min(mine.min(), theirs.min()) >= STAND_CLEARANCE_M)

    def stand_place(self, stand: int) -> np.ndarray:
        """``[2]`` m: where the aircraft of ``stand`` parks (its node, or beside it)."""
        return self._stand_xy[stand]

    def stand_lead_in(self, stand: int) -> np.ndarray:
        """``[0, 2]`` or ``[1, 2]``: the point off the map between a stand's node and its aircraft (empty when it parks on the node)."""
        place = self._stand_xy[stand]
        return place[None] if np.linalg.norm(place - self.xy[stand]) > 1e-6 else np.zeros((0, 2))

    def stand_heading(self, stand: int) -> float:
        """Nose-in heading at a stand: along its (first) edge towards the stand node, or from the node to a stand beside it."""
        place = self._stand_xy[stand]
        if len(self.stand_lead_in(stand)):
            d = place - self.xy[stand]
        else:
            nb = min(self.graph.neighbors(stand))
            d = self.xy[stand] - self.xy[nb]
        return float(np.arctan2(d[1], d[0]))

    def route(self, a: int, b: int) -> List[int]:
        """Shortest node route (runway edges penalised ×``RUNWAY_PENALTY``); raises ``nx.NetworkXNoPath``."""
        return nx.shortest_path(self.route_graph, a, b, weight="w")

    def entry_node(self, rw: RunwayUse, forward: bool) -> tuple:
        """Departure entry for direction a->b (``forward``) or b->a: ``(node, t)`` nearest the start threshold."""
        start = rw.paved[0] if forward else rw.paved[1]
        sign = 1.0 if forward else -1.0
        rel = sign * (rw.node_t - start)
        ok = rw.side_nodes & (rel > -50.0) & (rel < self.params.entry_search_m)
        pool = np.flatnonzero(ok) if ok.any() else np.flatnonzero(rw.side_nodes)
        k = pool[np.argmin(np.abs(rel[pool]))]
        return int(rw.nodes[k]), float(rw.node_t[k])

    def exit_nodes(self, rw: RunwayUse, forward: bool, t_min: float) -> List[tuple]:
        """Exit candidates ``(node, t)`` past ``t_min`` (direction-signed), in rolling order, forward-facing first."""
        sign = 1.0 if forward else -1.0
        out = []
        for k in np.flatnonzero(rw.side_nodes):
            if sign * (rw.node_t[k] - t_min) < 0:
                continue
            n = int(rw.nodes[k])
            fwd = max((float((self.xy[m] - self.xy[n]) @ (sign * rw.direction)) / max(np.linalg.norm(self.xy[m] - self.xy[n]), 1e-9)
                       for m in self.graph.neighbors(n) if self.graph.edges[n, m].get("seg_type", 0) != keys.RUNWAY), default=-1.0)
            out.append((0 if fwd > -0.2 else 1, sign * rw.node_t[k], n, float(rw.node_t[k])))
        out.sort()
        return [(n, t) for _, _, n, t in out]

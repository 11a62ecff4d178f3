"""Candidate routes of an agent through the directed segment graph: the anchors of the route decoder.

From the agent's current segment, a depth-first walk over ``succ`` edges enumerates every path up to a
branch length that grows with the agent's speed (the distance it may cover within the horizon); each
path is then extended along its straightest successors to the route length. Of these paths a diverse
set is kept: the straightest first, then farthest-point sampling on the paths' positions (so branches
that part at the first junctions are kept before ones that part late). Branches the agent cannot take at
its speed are not enumerated (:func:`reachable_turn`: a landing roll at 50 m/s passes the first exits), so
the enumeration budget goes to the exits it can reach. For an agent being pushed back (slow, moving against its
nose) up to ``reverse_routes`` of the paths come from the segment behind it, the way it will go on after the push.
Candidate 0 is always the straight line along the agent's heading, the only candidate for agents far from the
graph (airborne, off the map) and the fallback for vehicles on service roads that the map does not hold.

Paths depend only on the current segment, the branch-length bucket and the speed band, so they are
computed once per ``(segment, bucket, band)`` and cached; a scene only moves them to the agent's projection
on its segment and blends its lateral offset out over the first ``blend_m`` metres.

Each route is a polyline of ``num_points`` points every ``spacing_m`` metres of arc length, with the
type of the segment under each point (taxiway / runway / hold line, or ``OFF_GRAPH`` for the straight
extrapolation past a dead end and for the heading line). Route ideas as in lane-graph forecasting
(e.g. the route/goal candidates of TNT and the intention anchors of MTR), written for the directed
airfield graph.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from descent_pyg.core.config import RouteConfig
from descent_pyg.core.geometry import to_local, wrap_angle
from descent_pyg.core.keys import OFF_GRAPH
from descent_pyg.sampling.index import per_table

_COARSE = 5  # points per segment in route polylines (<= 6 m apart on a 30 m segment)
_SEPARATION_M = 5.0  # paths closer than this everywhere count as one
_TURN_WINDOW_M = 20.0  # arc half-window of a junction's heading change (the route decoder's speed anchors use 20 m)
_CACHE: Dict[int, Tuple[Any, "RouteTable"]] = {}


@dataclass
class Polyline:
    """A path's centreline from the start of its first segment: ``xy [n, 2]`` world m, ``cum [n]`` arc
    length (m), ``kind [n - 1]`` segment type of each piece."""

    xy: np.ndarray
    cum: np.ndarray
    kind: np.ndarray


class RouteTable:
    """Per-segment candidate paths of one segment table, built lazily.

    Args:
        table: The airfield's ``SegmentTable`` (``points``, ``heading``, ``length``, ``seg_type``, ``succ``).
        cfg: Route parameters.
    """

    def __init__(self, table: Any, cfg: RouteConfig) -> None:
        self.table, self.cfg = table, cfg
        succ = np.asarray(table.succ, dtype=np.int64).reshape(2, -1)
        order = np.argsort(succ[0], kind="stable")
        counts = np.bincount(succ[0], minlength=len(table.length))
        self.succ = np.split(succ[1][order], np.cumsum(counts)[:-1])
        self.length_m = cfg.spacing_m * (cfg.num_points - 1) + cfg.blend_m
        self._paths: Dict[Tuple[int, int], Tuple[np.ndarray, np.ndarray]] = {}
        self._chains: Dict[int, List[int]] = {}
        self._tails: Dict[int, List[int]] = {}
        heading = np.asarray(table.heading, dtype=np.float64)
        self._by_turn = [[int(b) for b in nxt[np.argsort(np.abs(wrap_angle(heading[nxt] - heading[a])), kind="stable")]]
                         for a, nxt in enumerate(self.succ)]  # successors, straightest first
        pts = np.asarray(table.points, dtype=np.float64)  # [N, P, 2]
        pick = np.linspace(0, pts.shape[1] - 1, _COARSE + 1).round().astype(np.int64)[:-1]
        self._coarse = pts[:, pick]  # [N, _COARSE, 2]
        ends = np.concatenate([self._coarse, pts[:, -1:]], axis=1)  # [N, _COARSE + 1, 2]
        self._piece_len = np.linalg.norm(np.diff(ends, axis=1), axis=-1)  # [N, _COARSE]
        self._seg_kind = np.asarray(table.seg_type, dtype=np.int64)

    def bucket(self, speed_mps: float, horizon_s: float) -> int:
        """Index of the smallest branch length in ``cfg.branch_lengths_m`` that covers the distance the
        agent may travel (``v * horizon * 1.2 + 60 m``, ``v`` the speed but at least ``cfg.branch_speed_floor_mps``,
        since a standing aircraft may set off; the last one beyond that)."""
        need = max(abs(speed_mps), self.cfg.branch_speed_floor_mps) * horizon_s * 1.2 + 60.0
        lengths = self.cfg.branch_lengths_m
        return int(min(np.searchsorted(lengths, need), len(lengths) - 1))

    def speed_band(self, speed_mps: float) -> int:
        """Index of the agent's speed band, ``floor(speed / reach_band_mps)`` (0 without reachability pruning);
        the band's lower edge is the speed the pruning assumes (never more than the agent's)."""
        if self.cfg.reach_brake_mps2 is None:
            return 0
        return int(abs(speed_mps) // self.cfg.reach_band_mps)

    def paths(self, seg: int, bucket: int, band: int = 0) -> Tuple[np.ndarray, np.ndarray]:
        """The kept paths from segment ``seg`` (straightest first), cached per ``(seg, bucket, band)``.

        Returns:
            ``(points [R, G, 2] float32 world m, kinds [R, G] int8)``: each path sampled every ``spacing_m`` from the start of
            ``seg``, ``G = num_points + 1 + ceil(length(seg) / spacing_m)`` (enough for any start on ``seg``).
        """
        key = (int(seg), int(bucket), int(band))
        if key not in self._paths:
            lines = self._build(int(seg), float(self.cfg.branch_lengths_m[bucket]), band * self.cfg.reach_band_mps)
            extra = int(np.ceil(float(self.table.length[seg]) / self.cfg.spacing_m)) + 1
            arcs = np.arange(self.cfg.num_points + extra) * self.cfg.spacing_m
            pts, kinds = resample(lines, arcs)
            self._paths[key] = (pts.astype(np.float32), kinds.astype(np.int8))  # ~27 kB an entry
        return self._paths[key]

    def _turn(self, path: List[int]) -> float:
        """Total heading change along a segment path (rad)."""
        heading = self.table.heading[path]
        return float(np.abs(wrap_angle(np.diff(heading))).sum())

    def _straightest(self, seg: int, path: List[int]) -> int:
        """The successor of ``seg`` with the smallest heading change that is not on ``path`` (-1: none)."""
        return next((s for s in self._by_turn[seg] if s not in path), -1)

    def _enumerate(self, start: int, branch_m: float, speed_mps: float = 0.0) -> List[List[int]]:
        """Successor paths from ``start`` up to ``branch_m`` (no segment twice), without the branches an agent at
        ``speed_mps`` cannot take (:func:`reachable_turn`, distances from the start of ``start``).

        The open path of the lowest cost is expanded first, one junction at a time (a step follows a successor
        and then its unbranched chain); the cost is the arc length plus ``cfg.branch_cost_m`` for every junction
        where the path left the straightest successor. With no cost (the default) paths grow evenly, shortest
        first, which keeps the branches that part early; with a cost the main line runs ahead of the fan-out
        behind its early exits. Once ``max_paths`` paths exist the open ones stop where they are (they are
        extended later along their straightest successors).
        """
        length, heading, brake = self.table.length, self.table.heading, self.cfg.reach_brake_mps2
        done: List[List[int]] = []
        first = float(length[start])
        heap: List[Tuple[float, int, float, List[int]]] = [(first, 0, first, [start])]  # (cost, order, arc, path)
        pushed = 1
        while heap and len(done) + len(heap) < self.cfg.max_paths:
            cost, _, dist, path = heapq.heappop(heap)
            nxt = [int(s) for s in self.succ[path[-1]] if s not in path]
            if brake is not None:
                nxt = [s for s in nxt if reachable_turn(speed_mps, float(wrap_angle(heading[s] - heading[path[-1]])), dist,
                                                        brake, self.cfg.anchor_lat_accel_mps2)]
            if dist >= branch_m or not nxt:
                done.append(path)
                continue
            straight = self._straightest(path[-1], path) if self.cfg.branch_cost_m > 0.0 else -1
            for s in nxt:
                step = [c for c in self._chain(s) if c not in path]
                grow = float(length[step].sum())
                branch = self.cfg.branch_cost_m if len(nxt) > 1 and s != straight else 0.0
                heapq.heappush(heap, (cost + grow + branch, pushed, dist + grow, path + step))
                pushed += 1
        return done + [p for _, _, _, p in sorted(heap)]

    def _chain(self, seg: int) -> List[int]:
        """``seg`` and its single successors up to the next branching, dead end or loop (cached)."""
        chain = self._chains.get(seg)
        if chain is None:
            chain = [seg]
            while len(self.succ[chain[-1]]) == 1 and int(self.succ[chain[-1]][0]) not in chain:
                chain.append(int(self.succ[chain[-1]][0]))
            self._chains[seg] = chain
        return chain

    def _extend(self, path: List[int]) -> List[int]:
        """``path`` continued along its straightest successors until it covers the route length (or meets
        itself)."""
        nxt = self._straightest(path[-1], path)
        if nxt < 0:
            return list(path)
        seen, out = set(path), list(path)
        for seg in self._tail(nxt):
            if seg in seen:
                break
            out.append(seg)
        return out

    def _tail(self, seg: int) -> List[int]:
        """``seg`` and its straightest successors up to the route length, a dead end or a loop (cached)."""
        tail = self._tails.get(seg)
        if tail is None:
            tail, dist = [seg], float(self.table.length[seg])
            while dist < self.length_m:
                nxt = self._straightest(tail[-1], tail)
                if nxt < 0:
                    break
                tail.append(nxt)
                dist += float(self.table.length[nxt])
            self._tails[seg] = tail
        return tail

    def polyline(self, path: List[int]) -> Polyline:
        """Centreline of a segment path: every segment's first ``_COARSE`` points, then the last end point."""
        xy = np.concatenate([self._coarse[path].reshape(-1, 2), self.table.points[path[-1], -1:]])  # [n, 2]
        kind = np.repeat(self._seg_kind[path], _COARSE)  # [n - 1]
        cum = np.concatenate([[0.0], np.cumsum(self._piece_len[path].reshape(-1))])
        return Polyline(xy, cum, kind)

    def _coarse_positions(self, path: List[int], arcs: np.ndarray) -> np.ndarray:
        """Positions ``[A, 2]`` at arc lengths ``arcs`` interpolated between the path's segment ends (clamped
        past its end): enough to tell branches apart."""
        ends = self.table.points[path, -1]  # [S, 2]
        xy = np.concatenate([self.table.points[path[0], :1], ends])
        cum = np.concatenate([[0.0], np.cumsum(self.table.length[path])])
        return np.stack([np.interp(arcs, cum, xy[:, 0]), np.interp(arcs, cum, xy[:, 1])], -1)

    def _build(self, start: int, branch_m: float, speed_mps: float) -> List[Polyline]:
        paths = self._enumerate(start, branch_m, speed_mps)
        paths = [paths[i] for i in np.argsort([self._turn(p) for p in paths], kind="stable")]
        # Farthest-point sampling on positions along the branch length (the part where paths differ).
        arcs = np.arange(0.0, branch_m + 1e-9, self.cfg.spacing_m)
        samples = np.stack([self._coarse_positions(p, arcs) for p in paths])  # [L, A, 2]
        chosen = [0]
        gap = np.linalg.norm(samples - samples[0], axis=-1).max(-1)  # [L] distance to the chosen set
        while len(chosen) < self.cfg.num_routes:
            nxt = int(np.argmax(gap))
            if gap[nxt] < _SEPARATION_M:
                break
            chosen.append(nxt)
            gap = np.minimum(gap, np.linalg.norm(samples - samples[nxt], axis=-1).max(-1))
        return [self.polyline(self._extend(paths[i])) for i in chosen]


def reachable_turn(speed_mps: float, turn_rad: float, dist_m: float, brake_mps2: float, lat_accel_mps2: float) -> bool:
    """Can an agent at ``speed_mps`` still take a junction ``dist_m`` ahead whose heading change is ``turn_rad``?

    The turn's speed limit is ``sqrt(lat_accel * R)`` with the heading change spread over ``2 * _TURN_WINDOW_M``
    of arc (``R = 2 * window / |turn|``, the curvature limit of the speed anchors); the agent can meet it when
    ``speed^2 - v_turn^2 <= 2 * brake * dist``. With the default brake (``routes.reach_brake_mps2`` 1.5 m/s², the
    low end of landing-roll deceleration, chosen on validation route coverage) this drops the exits a fast roll
    passes, the way landing aircraft take the first exit they have slowed down for; a taxiing agent below
    10 m/s (band 0) keeps every branch.
    """
    v_turn_sq = lat_accel_mps2 * 2.0 * _TURN_WINDOW_M / max(abs(turn_rad), 1e-6)
    return speed_mps * speed_mps - v_turn_sq <= 2.0 * brake_mps2 * max(dist_m, 0.0)


def resample(lines: List[Polyline], arcs: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Points ``[L, A, 2]`` and kinds ``[L, A]`` of every polyline at arc lengths ``arcs [A]``.

    Linear extrapolation past both ends (backwards along the first piece, forwards along the last); those
    points have kind ``OFF_GRAPH``.
    """
    pts = np.empty((len(lines), len(arcs), 2))
    kinds = np.empty((len(lines), len(arcs)), dtype=np.int64)
    for i, line in enumerate(lines):
        cum, xy = line.cum, line.xy
        piece = np.clip(np.searchsorted(cum, arcs, side="right") - 1, 0, len(cum) - 2)  # [A]
        frac = (arcs - cum[piece]) / np.maximum(cum[piece + 1] - cum[piece], 1e-9)
        pts[i] = xy[piece] + frac[:, None] * (xy[piece + 1] - xy[piece])
        kinds[i] = np.where((arcs < 0.0) | (arcs > cum[-1]), OFF_GRAPH, line.kind[piece])
    return pts, kinds


def route_table(table: Any, cfg: RouteConfig) -> RouteTable:
    """The shared :class:`RouteTable` of ``table`` (one per segment table and route configuration)."""
    table_routes = per_table(_CACHE, table, lambda t: {})
    key = repr(cfg)  # every field: candidate_routes reads the table's cfg (e.g. max_graph_distance_m)
    if key not in table_routes:
        table_routes[key] = RouteTable(table, cfg)
    return table_routes[key]


def candidate_routes(routes: RouteTable, cur: int, pos: np.ndarray, yaw: float, speed_mps: float,
                     horizon_s: float, cur_behind: Optional[int] = None) -> Tuple[np.ndarray, np.ndarray]:
    """The ``num_routes + 1`` candidate routes of one agent, in its own frame.

    Args:
        routes: The airfield's :class:`RouteTable`.
        cur: The agent's current segment.
        pos: ``[2]`` agent position (m, internal frame).
        yaw: Agent yaw (rad).
        speed_mps: Current speed (picks the branch length).
        horizon_s: Prediction horizon (s).
        cur_behind: The segment heading-consistent with ``yaw + pi`` (the way a pushback goes); its paths replace
            up to ``cfg.reverse_routes`` of the last forward paths when ``speed_mps < cfg.reverse_speed_mps``.

    Returns:
        ``(points [C, M, 2] float32 in the agent's frame, kinds [C, M] int64)``, ``C = num_routes + 1``.
        Row 0 is the heading line; the graph paths follow (forward ones first, then those behind), repeated
        cyclically when fewer exist. With ``cfg.heading_line_on_graph`` false, row 0 repeats the first graph path
        where graph paths exist, so the heading line is a candidate only of agents away from the graph.
    """
    cfg = routes.cfg
    m = cfg.num_points
    arcs = np.arange(m) * cfg.spacing_m  # [M]
    pos = np.asarray(pos, dtype=np.float64)
    heading = pos + arcs[:, None] * np.array([np.cos(yaw), np.sin(yaw)])  # [M, 2]
    pts, kinds = [heading[None]], [np.full((1, m), OFF_GRAPH)]
    ahead = _graph_paths(routes, cur, pos, speed_mps, horizon_s)
    behind = None
    if cur_behind is not None and cfg.reverse_routes > 0 and abs(speed_mps) < cfg.reverse_speed_mps:
        behind = _graph_paths(routes, cur_behind, pos, speed_mps, horizon_s)
    if behind is not None:
        n_behind = min(len(behind[0]), cfg.reverse_routes)
        n_ahead = 0 if ahead is None else min(len(ahead[0]), cfg.num_routes - n_behind)
        behind = (behind[0][:n_behind], behind[1][:n_behind])
        ahead = None if ahead is None else (ahead[0][:n_ahead], ahead[1][:n_ahead])
    for part in (ahead, behind):
        if part is not None and len(part[0]):
            pts.append(part[0])
            kinds.append(part[1])
    pts, kinds = np.concatenate(pts), np.concatenate(kinds)
    if len(pts) > 1:
        first = 0 if cfg.heading_line_on_graph else 1
        rows = np.r_[first, 1 + np.arange(cfg.num_routes) % (len(pts) - 1)]
    else:
        rows = np.zeros(cfg.num_routes + 1, int)
    local = to_local(pts[rows], pos[None], np.array([yaw]))
    return local.astype(np.float32), kinds[rows].astype(np.int64)


def _graph_paths(routes: RouteTable, seg: int, pos: np.ndarray, speed_mps: float,
                 horizon_s: float) -> Optional[Tuple[np.ndarray, np.ndarray]]:
    """The kept paths of segment ``seg`` moved to the agent's projection on it, its offset blended out over
    ``blend_m``: ``(points [R, M, 2] world m, kinds [R, M])``; None when ``seg`` lies farther than
    ``max_graph_distance_m`` from the agent."""
    cfg, table = routes.cfg, routes.table
    m = cfg.num_points
    seg_pts = table.points[seg]
    if np.linalg.norm(seg_pts - pos, axis=-1).min() > cfg.max_graph_distance_m:
        return None
    grid, grid_kind = routes.paths(seg, routes.bucket(speed_mps, horizon_s), routes.speed_band(speed_mps))  # [R, G, 2]
    j, frac = divmod(_projection_arc(seg_pts, pos) / cfg.spacing_m, 1.0)
    j = int(j)
    xy = grid[:, j:j + m] + frac * (grid[:, j + 1:j + m + 1] - grid[:, j:j + m])  # [R, M, 2]
    blend = np.clip(1.0 - np.arange(m) * cfg.spacing_m / cfg.blend_m, 0.0, 1.0)[None, :, None]  # [1, M, 1]
    return xy + blend * (pos - xy[:, :1]), grid_kind[:, j:j + m]


def _projection_arc(seg_pts: np.ndarray, pos: np.ndarray) -> float:
    """Arc length along the polyline ``seg_pts [P, 2]`` of the point nearest to ``pos``."""
    a, b = seg_pts[:-1], seg_pts[1:]
    d = b - a
    n2 = np.maximum((d * d).sum(-1), 1e-12)
    t = np.clip(((pos - a) * d).sum(-1) / n2, 0.0, 1.0)  # [P-1]
    dist = np.linalg.norm(a + t[:, None] * d - pos, axis=-1)
    i = int(np.argmin(dist))
    seg_len = np.sqrt(n2)
    return float(seg_len[:i].sum() + t[i] * seg_len[i])

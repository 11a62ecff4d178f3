"""Directed segment graph from the repaired node graph (DESCENT's map representation).

Consecutive edges are merged into chains between intersection nodes (degree != 2, or a change of
edge type / runway line); each chain is cut into ``ceil(L / cap)`` equal-length pieces (cap
``max_len_runway_m`` for runways, ``max_len_other_m`` otherwise), the cut points becoming new graph
nodes (type runway on runway chains, taxiway otherwise); each piece gives two directed segments
(rows ``2k`` and ``2k + 1``, each other's ``reverse``) with ``P`` points resampled by arc length.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import List, Tuple

import numpy as np

from descent_pyg.core import keys
from descent_pyg.core.geometry import to_local, wrap_angle
from descent_pyg.maps.graph_ops import NodeGraph
from descent_pyg.maps.raw import NODE_RUNWAY, NODE_TAXIWAY

SDF_SAMPLE_SPACING_M = 1.0


@dataclass
class Pieces:
    """Undirected pieces before doubling: ``points [K, P, 2]``, per-piece type/line/end nodes/length,
    the final node arrays and graph edges, and dense centreline samples for the SDF."""

    points: np.ndarray
    seg_type: np.ndarray
    line: np.ndarray
    start: np.ndarray
    end: np.ndarray
    length: np.ndarray
    node_xy: np.ndarray
    node_type: np.ndarray
    edges: np.ndarray
    edge_type: np.ndarray
    dense: np.ndarray


def walk_chains(g: NodeGraph) -> List[Tuple[List[int], int, int]]:
    """Maximal chains ``(node sequence, edge type, runway line)`` between intersection nodes."""
    adj: List[List[Tuple[int, int]]] = [[] for _ in range(g.num_nodes)]
    for e, (u, v) in enumerate(g.edges.tolist()):
        adj[u].append((v, e))
        adj[v].append((u, e))
    label = list(zip(g.edge_type.tolist(), g.edge_line.tolist()))
    is_break = [len(a) != 2 or label[a[0][1]] != label[a[1][1]] for a in adj]
    seen = np.zeros(len(g.edges), dtype=bool)
    chains = []

    def walk(start: int, nxt: int, e: int) -> None:
        nodes = [start]
        seen[e] = True
        cur = nxt
        while True:
            nodes.append(cur)
            if is_break[cur] or cur == start:
                break
            (n1, e1), (n2, e2) = adj[cur]
            nxt_node, nxt_e = (n2, e2) if e1 == e else (n1, e1)
            if seen[nxt_e]:
                break
            seen[nxt_e] = True
            cur, e = nxt_node, nxt_e
        chains.append((nodes, label[e][0], label[e][1]))

    for v in range(g.num_nodes):
        if is_break[v]:
            for n, e in adj[v]:
                if not seen[e]:
                    walk(v, n, e)
    for e in np.nonzero(~seen)[0]:
        if not seen[e]:
            u, v = g.edges[e]
            walk(int(u), int(v), int(e))
    return chains


def build_pieces(g: NodeGraph, max_len_runway_m: float, max_len_other_m: float, num_points: int) -> Pieces:
    """Cut chains into capped equal-length pieces and resample them (see module docstring)."""
    xy_list, type_list = [g.xy], [g.node_type]
    next_id = g.num_nodes
    pts, styp, line, start, end, length, edges, etypes, dense = [], [], [], [], [], [], [], [], []
    u = np.linspace(0.0, 1.0, num_points)
    for nodes, etype, eline in walk_chains(g):
        poly = g.xy[nodes]
        cum = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(poly, axis=0), axis=1))]
        total = cum[-1]
        cap = max_len_runway_m if etype == keys.RUNWAY else max_len_other_m
        n = max(1, int(np.ceil(total / cap - 1e-9)))
        cuts = total * np.arange(n + 1) / n
        cut_xy = np.stack([np.interp(cuts, cum, poly[:, 0]), np.interp(cuts, cum, poly[:, 1])], -1)
        ids = np.r_[nodes[0], next_id + np.arange(n - 1), nodes[-1]]
        xy_list.append(cut_xy[1:-1])
        type_list.append(np.full(n - 1, NODE_RUNWAY if etype == keys.RUNWAY else NODE_TAXIWAY))
        next_id += n - 1
        s = cuts[:-1, None] + (cuts[1:] - cuts[:-1])[:, None] * u[None]
        pts.append(np.stack([np.interp(s, cum, poly[:, 0]), np.interp(s, cum, poly[:, 1])], -1))
        styp.append(np.full(n, etype))
        line.append(np.full(n, eline if etype == keys.RUNWAY else -1))
        start.append(ids[:-1])
        end.append(ids[1:])
        length.append(np.diff(cuts))
        piece_of_node = np.searchsorted(cuts[1:-1], cum[1:-1], side="right")
        seq = np.r_[ids[0], _interleave(np.asarray(nodes[1:-1]), piece_of_node, ids[1:-1]), ids[-1]]
        edges.append(np.stack([seq[:-1], seq[1:]], 1))
        etypes.append(np.full(len(seq) - 1, etype))
        ds = np.linspace(0.0, total, max(2, int(np.ceil(total / SDF_SAMPLE_SPACING_M)) + 1))
        dense.append(np.stack([np.interp(ds, cum, poly[:, 0]), np.interp(ds, cum, poly[:, 1])], -1))
    cat = np.concatenate
    return Pieces(cat(pts), cat(styp).astype(np.int64), cat(line).astype(np.int64), cat(start).astype(np.int64),
                  cat(end).astype(np.int64), cat(length), cat(xy_list), cat(type_list).astype(np.int64),
                  cat(edges).astype(np.int64), cat(etypes).astype(np.int64), cat(dense))


def _interleave(inner_nodes: np.ndarray, piece_of_node: np.ndarray, cut_ids: np.ndarray) -> np.ndarray:
    """Inner chain nodes with the cut nodes inserted in arc-length order."""
    out = []
    for k in range(len(cut_ids) + 1):
        out.extend(inner_nodes[piece_of_node == k].tolist())
        if k < len(cut_ids):
            out.append(int(cut_ids[k]))
    return np.asarray(out, dtype=np.int64)


def centre_pose(points: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Arc-length midpoint ``[K, 2]`` and tangent yaw ``[K]`` of resampled pieces ``[K, P, 2]``.

    Points are equally spaced in arc length, so the midpoint lies halfway between the two middle
    samples (or on the middle one for odd ``P``); the yaw is that of the chord around it.
    """
    p = points.shape[1]
    lo, hi = (p - 1) // 2, p // 2
    centre = 0.5 * (points[:, lo] + points[:, hi])
    a, b = (points[:, lo], points[:, hi]) if lo != hi else (points[:, lo - 1], points[:, lo + 1])
    d = b - a
    return centre, np.arctan2(d[:, 1], d[:, 0])


def directed_arrays(pc: Pieces) -> dict:
    """Both travel directions of every piece, interleaved (rows 2k forward, 2k+1 reverse)."""
    k = len(pc.points)
    points = np.empty((2 * k,) + pc.points.shape[1:])
    points[0::2], points[1::2] = pc.points, pc.points[:, ::-1]
    centre, yaw = centre_pose(points)
    twice = lambda a: np.repeat(a, 2)  # noqa: E731
    start = np.empty(2 * k, dtype=np.int64)
    end = np.empty(2 * k, dtype=np.int64)
    start[0::2], start[1::2] = pc.start, pc.end
    end[0::2], end[1::2] = pc.end, pc.start
    reverse = np.arange(2 * k) ^ 1
    return dict(points=points, local_points=to_local(points, centre, yaw).astype(np.float32), center=centre,
                heading=wrap_angle(yaw), length=twice(pc.length), seg_type=twice(pc.seg_type),
                runway_id=twice(pc.line), start_node=start, end_node=end, reverse=reverse,
                succ=successors(start, end, reverse))


def successors(start: np.ndarray, end: np.ndarray, reverse: np.ndarray) -> np.ndarray:
    """``[2, E]`` pairs (a, b) with ``start[b] == end[a]`` and ``b != reverse[a]``."""
    order = np.argsort(start, kind="stable")
    counts = np.bincount(start, minlength=int(max(start.max(), end.max())) + 1)
    offsets = np.r_[0, np.cumsum(counts)]
    n_out = counts[end]
    src = np.repeat(np.arange(len(end)), n_out)
    pos = np.arange(n_out.sum()) - np.repeat(np.cumsum(n_out) - n_out, n_out)
    dst = order[offsets[end][src] + pos]
    keep = dst != reverse[src]
    return np.stack([src[keep], dst[keep]]).astype(np.int64)

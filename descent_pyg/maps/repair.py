"""Map repair of the raw semantic graphs (quirks measured in SOURCE.md), every repair counted.

Order: drop duplicate ways; merge near-coincident nodes (< ``merge_tol_m``); find runway lines and
rebuild each as one straight chain (ghost pieces collapsed, see :mod:`descent_pyg.maps.runways`);
insert junction nodes where edges cross without a shared node; keep the largest connected component.

Edge types follow docs/format.md §2.5's rule on the raw node codes, mapped to ``keys`` codes (hold
line, runway; exit/ramp/taxiway -> taxiway) and are carried explicitly through every repair.
Crossings joined: taxiway or hold-line edges with runway edges (``junction_runway_taxiway``) or with
each other (``junction_taxiway_taxiway``), and runway with runway edges inside the fence only
(``junction_runway_runway``; the 1609 m approach extensions cross out over the water, not on pavement).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Callable, Dict, List

import numpy as np
from scipy.spatial import cKDTree

from descent_pyg.core import keys
from descent_pyg.maps import graph_ops as go
from descent_pyg.maps import runways as rw
from descent_pyg.maps.raw import NODE_RUNWAY, NODE_TAXIWAY, RawGraph, amelia_semantic_type

log = logging.getLogger(__name__)
_EPS = 1e-9


@dataclass
class RepairedGraph:
    """Result of :func:`repair_graph`: the working graph, runway lines and repair counts."""

    graph: go.NodeGraph
    lines: List[rw.RunwayLine]
    junction_xy: np.ndarray
    repairs: Dict[str, int] = field(default_factory=dict)


def initial_graph(raw: RawGraph, xy: np.ndarray) -> go.NodeGraph:
    """Working graph of a raw map with §2.5 edge types."""
    nt = raw.node_type
    etype = go.keys_edge_type(amelia_semantic_type(nt[raw.edges[:, 0]], nt[raw.edges[:, 1]]))
    return go.NodeGraph(xy.copy(), nt.copy(), raw.edges.copy(), etype, np.full(len(etype), -1, dtype=np.int64))


def repair_graph(raw: RawGraph, xy: np.ndarray, merge_tol_m: float,
                 inside_fence: Callable[[np.ndarray], np.ndarray]) -> RepairedGraph:
    """Run every repair on a raw map.

    Args:
        raw: the raw graph.
        xy: ``[V, 2]`` its node positions in the internal frame (m).
        merge_tol_m: nodes closer than this are merged.
        inside_fence: ``[K, 2]`` metric points -> bool ``[K]``.
    """
    g = initial_graph(raw, xy)
    rep: Dict[str, int] = {"duplicate_ways": go.dedupe_edges(g)}
    rep["nodes_merged"] = go.merge_close_nodes(g, merge_tol_m)
    rep["duplicate_edges_after_merge"] = go.dedupe_edges(g)
    lines = rebuild_runways(g, merge_tol_m, rep)
    junction_xy = insert_crossings(g, merge_tol_m, inside_fence, rep)
    rep["nodes_removed_disconnected"] = go.keep_largest_component(g)
    if rep["nodes_removed_disconnected"]:
        log.warning("%s: dropped %d nodes outside the largest component", raw.source, rep["nodes_removed_disconnected"])
    log.debug("%s repairs: %s", raw.source, rep)
    return RepairedGraph(g, lines, junction_xy, rep)


def rebuild_runways(g: go.NodeGraph, merge_tol_m: float, rep: Dict[str, int]) -> List[rw.RunwayLine]:
    """Project runway nodes onto their fitted lines and rebuild each line as one ordered chain."""
    lines, edge_line = rw.cluster_runway_edges(g.xy, g.edges, g.edge_type == keys.RUNWAY)
    off = (g.edge_type == keys.RUNWAY) & (edge_line < 0)
    rep["runway_edges_off_line"] = int(off.sum())
    g.edge_type[off] = keys.TAXIWAY
    rep["runway_fold_backs"] = rw.count_fold_backs(g.xy, g.edges, edge_line)
    lengths = np.linalg.norm(g.xy[g.edges[:, 0]] - g.xy[g.edges[:, 1]], axis=1)
    old_len = float(lengths[edge_line >= 0].sum())
    members = [_line_nodes(g, line, edge_line, k) for k, line in enumerate(lines)]
    count = np.zeros(g.num_nodes, dtype=np.int64)
    for m in members:
        count[m] += 1
    new_xy = g.xy.copy()
    for k, (line, m) in enumerate(zip(lines, members)):
        t, _ = rw.axis_offsets(line, g.xy[m])
        new_xy[m] = line.point + t[:, None] * line.direction
    for v in np.nonzero(count > 1)[0]:
        on = [k for k, m in enumerate(members) if v in set(m.tolist())]
        new_xy[v] = _intersection(lines[on[0]], lines[on[1]], g.xy[v])
    rep["runway_nodes_projected"] = int((np.linalg.norm(new_xy - g.xy, axis=1) > 0.01).sum())
    g.xy = new_xy
    chains, labels = _line_chains(g, lines, members, edge_line, merge_tol_m)
    keep = edge_line < 0
    g.edges = np.concatenate([g.edges[keep], chains[:, :2]])
    g.edge_type = np.concatenate([g.edge_type[keep], np.full(len(chains), keys.RUNWAY)])
    g.edge_line = np.concatenate([edge_line[keep], chains[:, 2]])
    rep["runway_nodes_merged"] = go.merge_nodes(g, labels, g.xy[np.unique(labels, return_index=True)[1]])
    go.dedupe_edges(g)
    new_len = np.linalg.norm(g.xy[g.edges[:, 0]] - g.xy[g.edges[:, 1]], axis=1)[g.edge_line >= 0].sum()
    rep["runway_overlap_removed_m"] = int(round(old_len - new_len))
    return lines


def _line_nodes(g: go.NodeGraph, line: rw.RunwayLine, edge_line: np.ndarray, k: int) -> np.ndarray:
    """Nodes of line ``k``: its edges' ends plus loose runway nodes lying on it."""
    own = np.unique(g.edges[edge_line == k])
    t, perp = rw.axis_offsets(line, g.xy)
    loose = (g.node_type == NODE_RUNWAY) & (perp < rw.LINE_TOL_M) & (t >= line.t_min) & (t <= line.t_max)
    on_lines = np.zeros(g.num_nodes, dtype=bool)
    on_lines[np.unique(g.edges[edge_line >= 0])] = True
    return np.union1d(own, np.nonzero(loose & ~on_lines)[0])


def _intersection(a: rw.RunwayLine, b: rw.RunwayLine, fallback: np.ndarray) -> np.ndarray:
    mat = np.stack([a.direction, -b.direction], 1)
    if abs(np.linalg.det(mat)) < 1e-6:
        return fallback
    s = np.linalg.solve(mat, b.point - a.point)
    return a.point + s[0] * a.direction


def _line_chains(g: go.NodeGraph, lines: List[rw.RunwayLine], members: List[np.ndarray], edge_line: np.ndarray,
                 tol: float) -> tuple:
    """Chain edges ``[C, 3]`` (u, v, line) in axis order over covered stretches, plus merge labels [V]."""
    labels = np.arange(g.num_nodes)
    chains = []
    for k, (line, m) in enumerate(zip(lines, members)):
        t, _ = rw.axis_offsets(line, g.xy[m])
        order = np.argsort(t, kind="stable")
        m, t = m[order], t[order]
        same = np.diff(t) < tol
        for i in np.nonzero(same)[0]:
            labels[labels == labels[m[i + 1]]] = labels[m[i]]
        sel = g.edges[edge_line == k]
        ta, _ = rw.axis_offsets(line, g.xy[sel[:, 0]])
        tb, _ = rw.axis_offsets(line, g.xy[sel[:, 1]])
        lo, hi = np.minimum(ta, tb), np.maximum(ta, tb)
        mid = 0.5 * (t[:-1] + t[1:])
        covered = ((mid[:, None] >= lo[None] - tol) & (mid[:, None] <= hi[None] + tol)).any(1)
        use = covered & ~same
        chains.append(np.stack([m[:-1][use], m[1:][use], np.full(int(use.sum()), k)], 1))
    out = np.concatenate(chains) if chains else np.zeros((0, 3), dtype=np.int64)
    return out.astype(np.int64), labels


def _crossing_pairs(g: go.NodeGraph) -> tuple:
    """Properly crossing edge pairs (no shared node): ``(i, j, t_i, t_j)`` arrays."""
    a, b = g.xy[g.edges[:, 0]], g.xy[g.edges[:, 1]]
    length = np.linalg.norm(b - a, axis=1)
    pairs = cKDTree(0.5 * (a + b)).query_pairs(float(length.max()), output_type="ndarray")
    i, j = pairs[:, 0], pairs[:, 1]
    near = np.linalg.norm(0.5 * (a[i] + b[i]) - 0.5 * (a[j] + b[j]), axis=1) <= 0.5 * (length[i] + length[j])
    i, j = i[near], j[near]
    shared = (g.edges[i][:, :, None] == g.edges[j][:, None, :]).any((1, 2))
    i, j = i[~shared], j[~shared]
    r, s, q = b[i] - a[i], b[j] - a[j], a[j] - a[i]
    den = r[:, 0] * s[:, 1] - r[:, 1] * s[:, 0]
    ok = np.abs(den) > _EPS
    den = np.where(ok, den, 1.0)
    ti = (q[:, 0] * s[:, 1] - q[:, 1] * s[:, 0]) / den
    tj = (q[:, 0] * r[:, 1] - q[:, 1] * r[:, 0]) / den
    hit = ok & (ti > 0) & (ti < 1) & (tj > 0) & (tj < 1)
    return i[hit], j[hit], ti[hit], tj[hit]


def insert_crossings(g: go.NodeGraph, tol: float, inside_fence: Callable[[np.ndarray], np.ndarray],
                     rep: Dict[str, int]) -> np.ndarray:
    """Split crossing edges at a new shared junction node; returns junction positions ``[J, 2]``."""
    i, j, ti, tj = _crossing_pairs(g)
    is_rw = g.edge_type == keys.RUNWAY
    point = g.xy[g.edges[i, 0]] + ti[:, None] * (g.xy[g.edges[i, 1]] - g.xy[g.edges[i, 0]])
    both_rw = is_rw[i] & is_rw[j]
    keep = ~both_rw | inside_fence(point)
    i, j, ti, tj, point, both_rw = i[keep], j[keep], ti[keep], tj[keep], point[keep], both_rw[keep]
    any_rw = is_rw[i] | is_rw[j]
    rep["junction_runway_runway"] = int(both_rw.sum())
    rep["junction_runway_taxiway"] = int((any_rw & ~both_rw).sum())
    rep["junction_taxiway_taxiway"] = int((~any_rw).sum())
    if len(i) == 0:
        return np.zeros((0, 2))
    new_ids = g.num_nodes + np.arange(len(i))
    g.xy = np.concatenate([g.xy, point])
    g.node_type = np.concatenate([g.node_type, np.where(any_rw, NODE_RUNWAY, NODE_TAXIWAY)])
    cuts: Dict[int, list] = {}
    for e, t, v in zip(np.concatenate([i, j]), np.concatenate([ti, tj]), np.concatenate([new_ids, new_ids])):
        cuts.setdefault(int(e), []).append((float(t), int(v)))
    new_edges, new_type, new_line = [], [], []
    for e, items in cuts.items():
        chain = [int(g.edges[e, 0])] + [v for _, v in sorted(items)] + [int(g.edges[e, 1])]
        new_edges.extend(zip(chain[:-1], chain[1:]))
        new_type.extend([g.edge_type[e]] * (len(chain) - 1))
        new_line.extend([g.edge_line[e]] * (len(chain) - 1))
    keep_e = np.ones(len(g.edges), dtype=bool)
    keep_e[list(cuts)] = False
    g.edges = np.concatenate([g.edges[keep_e], np.asarray(new_edges, dtype=np.int64)])
    g.edge_type = np.concatenate([g.edge_type[keep_e], np.asarray(new_type, dtype=np.int64)])
    g.edge_line = np.concatenate([g.edge_line[keep_e], np.asarray(new_line, dtype=np.int64)])
    rep["junction_nodes_merged"] = go.merge_close_nodes(g, tol)
    go.dedupe_edges(g)
    return point

"""Array-level operations on an undirected node graph with typed edges (used by map repair).

A graph here is ``xy [V, 2]``, ``node_type [V]`` and per-edge ``edges [E, 2]`` (``u < v``),
``edge_type [E]`` (keys code) and ``edge_line [E]`` (runway line index or -1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from descent_pyg.core import keys
from descent_pyg.maps.raw import NODE_HOLD_LINE, NODE_RUNWAY

# Which node type survives when nodes merge (lower rank wins), indexed by Amelia node code 0..5.
_NODE_RANK_LUT = np.array([5, 1, 2, 0, 3, 4])
# Which edge survives among duplicates (lower rank wins).
_EDGE_RANK = np.array([2, 0, 1])  # indexed by keys code: taxiway 2, runway 0, hold line 1
# Amelia semantic code -> keys code (exit and ramp are taxiway-like surfaces).
AMELIA_TO_KEYS = {NODE_HOLD_LINE: keys.HOLD_LINE, NODE_RUNWAY: keys.RUNWAY}


@dataclass
class NodeGraph:
    """Mutable working graph (see module docstring for the arrays)."""

    xy: np.ndarray
    node_type: np.ndarray
    edges: np.ndarray
    edge_type: np.ndarray
    edge_line: np.ndarray

    @property
    def num_nodes(self) -> int:
        return len(self.xy)


def keys_edge_type(amelia_code: np.ndarray) -> np.ndarray:
    """Amelia semantic code -> ``keys`` segment type (hold line, runway; everything else taxiway)."""
    out = np.full(len(amelia_code), keys.TAXIWAY, dtype=np.int64)
    for code, k in AMELIA_TO_KEYS.items():
        out[amelia_code == code] = k
    return out


def dedupe_edges(g: NodeGraph) -> int:
    """Drop self loops and duplicate edges in place (runway > hold line > taxiway wins); returns count."""
    e = np.sort(g.edges, axis=1)
    keep = e[:, 0] != e[:, 1]
    e, et, el = e[keep], g.edge_type[keep], g.edge_line[keep]
    order = np.lexsort((_EDGE_RANK[et], e[:, 1], e[:, 0]))
    e, et, el = e[order], et[order], el[order]
    first = np.r_[True, (np.diff(e, axis=0) != 0).any(1)] if len(e) else np.zeros(0, bool)
    dropped = len(g.edges) - int(first.sum())
    g.edges, g.edge_type, g.edge_line = e[first], et[first], el[first]
    return dropped


def merge_nodes(g: NodeGraph, labels: np.ndarray, xy_new: np.ndarray = None) -> int:
    """Collapse nodes with equal ``labels`` into one (mean position unless ``xy_new`` [K, 2] given).

    The merged node keeps the highest-priority type (runway > hold line > exit > taxiway > other).
    Returns the number of nodes removed.
    """
    uniq, inv = np.unique(labels, return_inverse=True)
    k = len(uniq)
    if xy_new is None:
        cnt = np.bincount(inv, minlength=k).astype(np.float64)
        xy_new = np.stack([np.bincount(inv, g.xy[:, i], minlength=k) / cnt for i in range(2)], -1)
    rank = _NODE_RANK_LUT[g.node_type]
    order = np.lexsort((rank, inv))
    first = order[np.r_[True, np.diff(inv[order]) != 0]]
    removed = g.num_nodes - k
    g.xy, g.node_type, g.edges = xy_new, g.node_type[first], inv[g.edges]
    return removed


def merge_close_nodes(g: NodeGraph, tol_m: float) -> int:
    """Merge clusters of nodes closer than ``tol_m`` (transitively); returns nodes removed."""
    pairs = cKDTree(g.xy).query_pairs(tol_m, output_type="ndarray")
    if len(pairs) == 0:
        return 0
    labels = component_labels(g.num_nodes, pairs)
    return merge_nodes(g, labels)


def component_labels(num_nodes: int, pairs: np.ndarray) -> np.ndarray:
    """Connected-component label per node of the graph given by ``pairs`` ``[K, 2]``."""
    adj = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(num_nodes, num_nodes))
    return connected_components(adj, directed=False)[1]


def keep_largest_component(g: NodeGraph) -> int:
    """Keep the largest connected component (isolated nodes dropped); returns nodes removed."""
    labels = component_labels(g.num_nodes, g.edges)
    counts = np.bincount(labels)
    keep = labels == int(np.argmax(counts))
    if keep.all():
        return 0
    new_index = np.cumsum(keep) - 1
    ekeep = keep[g.edges[:, 0]]
    g.edges = new_index[g.edges[ekeep]]
    g.edge_type, g.edge_line = g.edge_type[ekeep], g.edge_line[ekeep]
    g.xy, g.node_type = g.xy[keep], g.node_type[keep]
    return int((~keep).sum())

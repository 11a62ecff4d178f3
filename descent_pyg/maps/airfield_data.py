"""The arrays of a built airfield: directed segment table, runways and the :class:`Airfield` record.

Plain numpy / networkx containers, shared by the builder (:mod:`descent_pyg.maps.airfield`) and the on-disk
cache (:mod:`descent_pyg.maps.cache`), which both import this module and not each other's records. The
PyG form of the segment graph is :func:`descent_pyg.data.heterograph.airfield_to_pyg`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, List

import networkx as nx
import numpy as np

from descent_pyg.core.airports import Airport
from descent_pyg.core.config import MapConfig
from descent_pyg.maps.sdf import SDFRaster


@dataclass
class SegmentTable:
    """``N`` directed segments (both travel directions as separate rows ``2k``/``2k+1``).

    Shapes:
        points ``[N, P, 2]`` float64 world metres in travel order; local_points ``[N, P, 2]`` float32 in
        the segment frame (origin = centre, +x = heading); center ``[N, 2]``; heading, length ``[N]``;
        seg_type, runway_id, start_node, end_node, reverse ``[N]`` int64; succ ``[2, E]`` int64.
    """

    points: np.ndarray
    local_points: np.ndarray
    center: np.ndarray
    heading: np.ndarray
    length: np.ndarray
    seg_type: np.ndarray
    runway_id: np.ndarray
    start_node: np.ndarray
    end_node: np.ndarray
    reverse: np.ndarray
    succ: np.ndarray

    def __len__(self) -> int:
        return len(self.length)


@dataclass
class Runway:
    """One physical runway line (ends include AmeliaMaps' 1609 m extensions).

    ``end_a`` is where the lower-numbered direction starts; ``heading_ab`` its yaw.
    """

    id: int
    name: str
    end_a: np.ndarray
    end_b: np.ndarray
    node_path: List[int]
    segments_ab: List[int]
    segments_ba: List[int]
    heading_ab: float


@dataclass
class Airfield:
    """Everything the other layers need about one airport's surface (built by :mod:`descent_pyg.maps.airfield`)."""

    icao: str
    airport: Airport
    cfg: MapConfig
    node_xy: np.ndarray
    node_type: np.ndarray
    graph: nx.Graph
    segments: SegmentTable
    runways: List[Runway]
    hold_line_xy: np.ndarray
    sdf: SDFRaster
    repairs: Dict[str, int]
    source: str
    junction_xy: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    build_seconds: float = 0.0
    cached: bool = False


def make_graph(node_xy: np.ndarray, node_type: np.ndarray, edges: np.ndarray, edge_type: np.ndarray) -> nx.Graph:
    """Undirected networkx graph on ``0..V-1`` with edge ``length``/``seg_type`` and node ``node_type``."""
    g = nx.Graph()
    g.add_nodes_from((i, {"node_type": int(t)}) for i, t in enumerate(node_type.tolist()))
    length = np.linalg.norm(node_xy[edges[:, 0]] - node_xy[edges[:, 1]], axis=1)
    g.add_edges_from((int(u), int(v), {"length": float(d), "seg_type": int(t)})
                     for (u, v), d, t in zip(edges.tolist(), length.tolist(), edge_type.tolist()))
    return g

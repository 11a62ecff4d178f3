"""The raw (unrepaired) airfield node graph, as read from either map source.

Both readers (shipped OSM XML and Amelia's ``semantic_graph.pkl``) produce the same
:class:`RawGraph`, canonicalised so that the same map gives identical arrays whichever file it came
from: nodes sorted by OSM id, undirected edges as ``(min, max)`` index pairs in the order read
(duplicates kept; repair drops and counts them).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Union

import numpy as np

from descent_pyg.core.errors import DescentInputError
from descent_pyg.core.geodesy import AirportFrame

# Amelia node type codes (docs/format.md §2.3).
NODE_BOUNDING, NODE_HOLD_LINE, NODE_EXIT, NODE_RUNWAY, NODE_TAXIWAY, NODE_RAMP = 0, 1, 2, 3, 4, 5
VALID_NODE_TYPES = (0, 1, 2, 3, 4, 5)


@dataclass
class RawGraph:
    """Undirected airfield node graph before repair.

    Attributes:
        osm_id: ``[V]`` int64 node ids (sorted ascending).
        lat, lon: ``[V]`` float64 degrees.
        node_type: ``[V]`` int64 Amelia node codes.
        edges: ``[E, 2]`` int64 node index pairs (``u < v``), duplicates possible.
        source: the file the graph was read from.
    """

    osm_id: np.ndarray
    lat: np.ndarray
    lon: np.ndarray
    node_type: np.ndarray
    edges: np.ndarray
    source: str

    def xy(self, frame: AirportFrame) -> np.ndarray:
        """``[V, 2]`` node positions in the internal metric frame (m)."""
        return frame.latlon_to_metric(self.lat, self.lon)


def build_raw_graph(
    osm_id: np.ndarray,
    lat: np.ndarray,
    lon: np.ndarray,
    node_type: np.ndarray,
    edge_ids: np.ndarray,
    source: Union[str, Path],
) -> RawGraph:
    """Validate node arrays and map id-pair edges to canonical index pairs.

    Args:
        osm_id, lat, lon, node_type: ``[V]`` per-node values in file order.
        edge_ids: ``[E, 2]`` node ids of each undirected edge.
        source: file name used in error messages.

    Raises:
        DescentInputError: duplicate node ids, NaN / out-of-range coordinates, unknown node types,
            edges referring to missing nodes, self-loop-only files or an empty graph.
    """
    osm_id = np.asarray(osm_id, dtype=np.int64)
    lat = np.asarray(lat, dtype=np.float64)
    lon = np.asarray(lon, dtype=np.float64)
    node_type = np.asarray(node_type, dtype=np.int64)
    if len(osm_id) == 0:
        raise DescentInputError("map has no nodes", file=source)
    order = np.argsort(osm_id, kind="stable")
    osm_id, lat, lon, node_type = osm_id[order], lat[order], lon[order], node_type[order]
    _check_nodes(osm_id, lat, lon, node_type, order, source)
    edge_ids = np.asarray(edge_ids, dtype=np.int64).reshape(-1, 2)
    idx = np.searchsorted(osm_id, edge_ids)
    idx = np.clip(idx, 0, len(osm_id) - 1)
    missing = osm_id[idx] != edge_ids
    if missing.any():
        row = int(np.nonzero(missing.any(1))[0][0])
        raise DescentInputError(f"edge refers to unknown node id {int(edge_ids[row][missing[row]][0])}",
                                file=source, row=row + 1, field="nd ref")
    edges = np.sort(idx, axis=1)
    edges = edges[edges[:, 0] != edges[:, 1]]
    if len(edges) == 0:
        raise DescentInputError("map has no edges", file=source)
    return RawGraph(osm_id, lat, lon, node_type, edges, str(source))


def _check_nodes(osm_id: np.ndarray, lat: np.ndarray, lon: np.ndarray, node_type: np.ndarray,
                 order: np.ndarray, source: Union[str, Path]) -> None:
    dup = np.nonzero(np.diff(osm_id) == 0)[0]
    if len(dup):
        raise DescentInputError(f"duplicate node id {int(osm_id[dup[0]])}", file=source, row=int(order[dup[0]]) + 1, field="id")
    for name, values, bound in (("lat", lat, 90.0), ("lon", lon, 180.0)):
        bad = np.nonzero(~np.isfinite(values) | (np.abs(values) > bound))[0]
        if len(bad):
            raise DescentInputError(f"coordinate {values[bad[0]]!r} is NaN or out of range",
                                    file=source, row=int(order[bad[0]]) + 1, field=name)
    bad = np.nonzero(~np.isin(node_type, VALID_NODE_TYPES))[0]
    if len(bad):
        raise DescentInputError(f"unknown node_type {int(node_type[bad[0]])}", file=source,
                                row=int(order[bad[0]]) + 1, field="node_type")


def amelia_semantic_type(type_u: np.ndarray, type_v: np.ndarray) -> np.ndarray:
    """docs/format.md §2.5 edge rule on node codes, vectorised; returns Amelia codes ``[E]``.

    Equal end types give that type; otherwise the end that is not a runway (u unless u is a runway);
    a hold line at either end then forces 1 and an exit at either end forces 2.
    """
    sem = np.where(type_u == type_v, type_u, np.where(type_u == NODE_RUNWAY, type_v, type_u))
    sem = np.where((type_u == NODE_HOLD_LINE) | (type_v == NODE_HOLD_LINE), NODE_HOLD_LINE, sem)
    return np.where((type_u == NODE_EXIT) | (type_v == NODE_EXIT), NODE_EXIT, sem)

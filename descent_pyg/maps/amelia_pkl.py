"""Amelia's ``semantic_graph.pkl`` (docs/format.md §2.5): reader and writer.

Security: unpickling can run arbitrary code. :func:`read_semantic_graph` therefore uses
:class:`RestrictedUnpickler`, whose ``find_class`` admits only the numpy array/dtype/scalar
reconstructors, networkx graph and view classes, and plain builtin containers; anything else raises
:class:`~descent_pyg.core.errors.DescentInputError`. Even so, load pickles only from a data root the
user named explicitly (the package never looks for pickles on its own).

Written structure: ``map_infos['all_polylines']`` float32 ``(E, 10)`` one row per directed edge
``[lat_s, lon_s, x_s, y_s, lat_e, lon_e, x_e, y_e, semantic_type, row_id]`` (x/y km, x north), the
§2.5 type rule on node codes; ``map_infos[<type name>]`` lists of ``{'id', 'type', 'polyline_index'}``
(id = row id, type = semantic code; Amelia's exact dict contents are not documented, this is a best
reconstruction); ``hold_lines`` float32 ``(M, 6)`` one row per hold-line edge endpoint;
``graph_networkx`` a directed graph with node attrs ``x`` = lon, ``y`` = lat, ``node_type``.
The reader takes nodes and edges from ``graph_networkx`` (float64 lat/lon; the float32 polylines lose
about 1 m).
"""

from __future__ import annotations

import io
import os
import pickle
from pathlib import Path
from typing import Any, Dict, Union

import networkx as nx
import numpy as np

from descent_pyg.core.airports import get_airport
from descent_pyg.core.errors import DescentInputError
from descent_pyg.core.geodesy import AirportFrame
from descent_pyg.maps.raw import RawGraph, amelia_semantic_type, build_raw_graph

SEMANTIC_NAMES = ("bounding", "hold_line", "exit", "thr_id", "taxiway", "ramp")
_LIST_KEYS = ("hold_line", "exit", "thr_id", "taxiway", "ramp")
_ALLOWED = {
    "builtins": {"dict", "list", "tuple", "set", "frozenset", "int", "float", "str", "bytes", "bool", "complex", "slice"},
    "collections": {"OrderedDict", "defaultdict"},
    "numpy": {"ndarray", "dtype", "float32", "float64", "int64", "int32", "bool_"},
    "numpy.core.multiarray": {"_reconstruct", "scalar"},
    "numpy._core.multiarray": {"_reconstruct", "scalar"},
    "numpy.core.numeric": {"_frombuffer"},
    "numpy._core.numeric": {"_frombuffer"},
    "networkx.classes.graph": {"Graph"},
    "networkx.classes.digraph": {"DiGraph"},
    "networkx.classes.multigraph": {"MultiGraph"},
    "networkx.classes.multidigraph": {"MultiDiGraph"},
    "networkx.classes.coreviews": {"AtlasView", "AdjacencyView", "MultiAdjacencyView", "UnionAtlas",
                                   "UnionAdjacency", "UnionMultiInner", "UnionMultiAdjacency"},
    "networkx.classes.reportviews": {"NodeView", "EdgeView", "OutEdgeView", "InEdgeView", "DegreeView",
                                     "OutMultiEdgeView", "InMultiEdgeView", "MultiEdgeView"},
}


class RestrictedUnpickler(pickle._Unpickler):  # type: ignore[name-defined]
    """Unpickler that only resolves the classes in ``_ALLOWED`` (numpy, networkx, builtins).

    It derives from the pure-Python unpickler, whose memo is a dict: the C unpickler sizes its memo array
    by the largest ``PUT`` index, so a damaged byte could make it allocate gigabytes (seen in fuzzing:
    42 s and several GB for one 150 kB file). The pure-Python one reads a real pkl at about 10 MB/s.
    """

    def find_class(self, module: str, name: str) -> Any:
        if name in _ALLOWED.get(module, ()):
            return super().find_class(module, name)
        raise pickle.UnpicklingError(f"forbidden class {module}.{name}")


def read_semantic_graph(path: Union[str, Path]) -> Dict[str, Any]:
    """Load a semantic_graph.pkl with :class:`RestrictedUnpickler`; errors name the file."""
    path = Path(path)
    if not path.is_file():
        raise DescentInputError("semantic_graph.pkl not found", file=path)
    try:
        obj = RestrictedUnpickler(io.BytesIO(path.read_bytes())).load()
    except Exception as exc:  # damaged pickles raise many types (incl. MemoryError on absurd lengths)
        raise DescentInputError(f"cannot unpickle ({exc})", file=path) from None
    if not isinstance(obj, dict):
        raise DescentInputError(f"top level is {type(obj).__name__}, expected dict", file=path)
    for key in ("map_infos", "graph_networkx"):
        if key not in obj:
            raise DescentInputError("missing key", file=path, field=key)
    if not isinstance(obj["graph_networkx"], nx.Graph):
        raise DescentInputError("not a networkx graph", file=path, field="graph_networkx")
    return obj


def raw_graph_from_pkl(path: Union[str, Path]) -> RawGraph:
    """The raw node graph stored in a semantic_graph.pkl's ``graph_networkx``."""
    g = read_semantic_graph(path)["graph_networkx"]
    try:
        return _raw_graph(g, path)
    except (AttributeError, TypeError, KeyError) as exc:  # a damaged graph object (e.g. its adjacency not a dict)
        raise DescentInputError(f"damaged networkx graph ({type(exc).__name__}: {exc})", file=path,
                                field="graph_networkx") from None


def _raw_graph(g: nx.Graph, path: Union[str, Path]) -> RawGraph:
    ids, lat, lon, types = [], [], [], []
    for row, (n, attrs) in enumerate(g.nodes(data=True), start=1):
        for key in ("x", "y", "node_type"):
            if key not in attrs:
                raise DescentInputError("node lacks attribute", file=path, row=row, field=f"graph_networkx.{key}")
        ids.append(n)
        lon.append(attrs["x"])
        lat.append(attrs["y"])
        types.append(attrs["node_type"])
    try:
        arrays = [np.asarray(v, dtype=dt) for v, dt in ((ids, np.int64), (lat, np.float64), (lon, np.float64), (types, np.int64))]
        edge_ids = np.asarray(list(g.edges()), dtype=np.int64).reshape(-1, 2)
    except (TypeError, ValueError, OverflowError) as exc:
        raise DescentInputError(f"non-numeric node data ({exc})", file=path, field="graph_networkx") from None
    edge_ids = np.unique(np.sort(edge_ids, axis=1), axis=0)  # both directions -> one undirected edge
    return build_raw_graph(*arrays, edge_ids, source=path)


def semantic_graph_dict(raw: RawGraph, frame: AirportFrame) -> Dict[str, Any]:
    """Amelia's pkl dictionary for a raw node graph (both directions of every edge)."""
    edges = np.concatenate([raw.edges, raw.edges[:, ::-1]])
    u, v = edges[:, 0], edges[:, 1]
    x_km, y_km = frame.latlon_to_xy_km(raw.lat, raw.lon)
    sem = amelia_semantic_type(raw.node_type[u], raw.node_type[v])
    rows = np.arange(len(edges))
    poly = np.stack([raw.lat[u], raw.lon[u], x_km[u], y_km[u], raw.lat[v], raw.lon[v], x_km[v], y_km[v], sem, rows], 1)
    infos: Dict[str, Any] = {"all_polylines": poly.astype(np.float32)}
    for key in _LIST_KEYS:
        code = SEMANTIC_NAMES.index(key)
        infos[key] = [{"id": int(r), "type": code, "polyline_index": int(r)} for r in rows[sem == code]]
    ends = np.concatenate([u, v])
    hl = ends[raw.node_type[ends] == 1]
    hold = np.stack([raw.lat[hl], raw.lon[hl], x_km[hl], y_km[hl], raw.node_type[hl], raw.osm_id[hl]], 1)
    graph = nx.DiGraph()
    graph.add_nodes_from((int(i), {"x": float(lo), "y": float(la), "node_type": int(t)})
                         for i, la, lo, t in zip(raw.osm_id, raw.lat, raw.lon, raw.node_type))
    graph.add_edges_from((int(raw.osm_id[a]), int(raw.osm_id[b])) for a, b in edges)
    return {"map_infos": infos, "hold_lines": hold.astype(np.float32).reshape(-1, 6), "graph_networkx": graph}


def write_semantic_graph(path: Union[str, Path], airfield_or_node_graph: RawGraph, frame: AirportFrame) -> Path:
    """Write a semantic_graph.pkl atomically (temporary file + rename).

    Args:
        path: output file.
        airfield_or_node_graph: the raw (unrepaired) node graph, e.g. ``read_osm(shipped_map_path(icao))``;
            writing the raw graph means reading the file back and repairing reproduces the airfield.
        frame: the airport frame of the x/y columns (limits.json ``ref_lat``/``ref_lon``).
    """
    if not isinstance(airfield_or_node_graph, RawGraph):
        raise TypeError("write_semantic_graph needs the raw node graph (RawGraph); see write_semantic_graph_for_airport")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    with open(tmp, "wb") as fh:
        pickle.dump(semantic_graph_dict(airfield_or_node_graph, frame), fh, protocol=4)
    os.replace(tmp, path)
    return path


def write_semantic_graph_for_airport(icao: str, out_path: Union[str, Path]) -> Path:
    """semantic_graph.pkl of a registry airport from its shipped OSM map (registry reference point)."""
    from descent_pyg.maps.osm import read_osm, shipped_map_path

    return write_semantic_graph(out_path, read_osm(shipped_map_path(icao)), get_airport(icao).frame)

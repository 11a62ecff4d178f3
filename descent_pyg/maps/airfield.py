"""The airfield: repaired node graph, directed segment table, runways and SDF raster of one airport.

``load_airfield`` reads the shipped OSM map (or a user's Amelia ``semantic_graph.pkl``), repairs it
(:mod:`descent_pyg.maps.repair`), builds the directed segment graph (:mod:`descent_pyg.maps.segments`)
and the distance raster (:mod:`descent_pyg.maps.sdf`), and caches the arrays on disk
(:mod:`descent_pyg.maps.cache`).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional

import networkx as nx
import numpy as np
import torch
from torch_geometric.data import HeteroData

from descent_pyg.core import keys
from descent_pyg.core.airports import Airport, get_airport
from descent_pyg.core.config import MapConfig
from descent_pyg.maps import runways as rw
from descent_pyg.maps.raw import NODE_HOLD_LINE
from descent_pyg.maps.sdf import SDFRaster

log = logging.getLogger(__name__)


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
    """Everything the other layers need about one airport's surface (see the module docstring)."""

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

    def to_pyg(self) -> HeteroData:
        """PyG form: ``segment`` store (points local ``[N, P, 2]`` float32, pos ``[N, 2]``, yaw, seg_type,
        length, runway_id ``[N]``) and ``('segment', 'succ', 'segment').edge_index`` ``[2, E]``."""
        s = self.segments
        data = HeteroData()
        store = data[keys.SEGMENT]
        store.points = torch.from_numpy(s.local_points.copy())
        store.pos = torch.from_numpy(s.center.astype(np.float32))
        store.yaw = torch.from_numpy(s.heading.astype(np.float32))
        store.seg_type = torch.from_numpy(s.seg_type.copy())
        store.length = torch.from_numpy(s.length.astype(np.float32))
        store.runway_id = torch.from_numpy(s.runway_id.copy())
        store.num_nodes = len(s)
        data[keys.SUCC].edge_index = torch.from_numpy(s.succ.copy())
        data.airport = self.icao
        return data


def make_graph(node_xy: np.ndarray, node_type: np.ndarray, edges: np.ndarray, edge_type: np.ndarray) -> nx.Graph:
    """Undirected networkx graph on ``0..V-1`` with edge ``length``/``seg_type`` and node ``node_type``."""
    g = nx.Graph()
    g.add_nodes_from((i, {"node_type": int(t)}) for i, t in enumerate(node_type.tolist()))
    length = np.linalg.norm(node_xy[edges[:, 0]] - node_xy[edges[:, 1]], axis=1)
    g.add_edges_from((int(u), int(v), {"length": float(d), "seg_type": int(t)})
                     for (u, v), d, t in zip(edges.tolist(), length.tolist(), edge_type.tolist()))
    return g


def make_runways(lines: List[rw.RunwayLine], seg: SegmentTable, node_xy: np.ndarray) -> List[Runway]:
    """Runway records in line order, with names, ordered node paths and segment lists."""
    suffix = rw.parallel_suffixes(lines)
    out = []
    for k, line in enumerate(lines):
        name, _ = rw.runway_name(line.direction, *suffix[k])
        d = rw.low_direction(line.direction)
        on = np.nonzero(seg.runway_id == k)[0]
        nodes = np.unique(np.r_[seg.start_node[on], seg.end_node[on]])
        t_nodes = (node_xy[nodes] - line.point) @ d
        path = nodes[np.argsort(t_nodes, kind="stable")]
        t_seg = (seg.center[on] - line.point) @ d
        fwd = np.cos(seg.heading[on] - np.arctan2(d[1], d[0])) > 0
        ab = on[fwd][np.argsort(t_seg[fwd], kind="stable")]
        ba = on[~fwd][np.argsort(-t_seg[~fwd], kind="stable")]
        out.append(Runway(k, name, node_xy[path[0]].copy(), node_xy[path[-1]].copy(), path.tolist(),
                          ab.tolist(), ba.tolist(), float(np.arctan2(d[1], d[0]))))
    return out


def build_airfield(icao: str, raw_source: "object", cfg: MapConfig, airport: Optional[Airport] = None) -> Airfield:
    """Repair, segment and rasterise one raw map (no caching).

    Args:
        icao: airport code.
        raw_source: a :class:`~descent_pyg.maps.raw.RawGraph`.
        cfg: map parameters.
        airport: registry entry (its frame and fence); defaults to ``get_airport(icao)``.
    """
    from descent_pyg.maps.repair import repair_graph
    from descent_pyg.maps.sdf import build_sdf
    from descent_pyg.maps.segments import build_pieces, directed_arrays

    t0 = time.perf_counter()
    airport = airport or get_airport(icao)
    frame = airport.frame

    def inside(points: np.ndarray) -> np.ndarray:
        return airport.inside_fence(*frame.metric_to_latlon(points))

    rep = repair_graph(raw_source, raw_source.xy(frame), cfg.merge_tol_m, inside)
    pieces = build_pieces(rep.graph, cfg.max_len_runway_m, cfg.max_len_other_m, cfg.points_per_segment)
    seg = SegmentTable(**directed_arrays(pieces))
    sdf = build_sdf(pieces.dense, airport.fence_bounds_metric(), cfg.sdf_margin_m, cfg.sdf_resolution_m)
    hold = rep.graph.xy[rep.graph.node_type == NODE_HOLD_LINE]
    field_ = Airfield(icao, airport, cfg, pieces.node_xy, pieces.node_type,
                      make_graph(pieces.node_xy, pieces.node_type, pieces.edges, pieces.edge_type), seg,
                      make_runways(rep.lines, seg, pieces.node_xy), hold, sdf, rep.repairs, raw_source.source,
                      rep.junction_xy)
    field_.build_seconds = time.perf_counter() - t0
    return field_


def load_airfield(icao: str, data_root: Optional[Path] = None, cfg: Optional[MapConfig] = None,
                  use_cache: bool = True) -> Airfield:
    """Airfield of one airport, from the on-disk cache when it is current.

    Args:
        icao: ICAO code of a registry airport.
        data_root: ``None`` for the shipped OSM map; otherwise an Amelia root holding
            ``graph_data_<ver>/<icao>/semantic_graph.pkl`` (``a10v01os`` preferred, else the first
            ``graph_data_*`` folder, sorted, that has the airport) and ``assets/<icao>/limits.json``
            (whose reference point sets the frame). Pickles are only loaded from a root the caller named.
        cfg: map parameters (defaults to ``MapConfig()``).
        use_cache: read/write the cache (``cfg.cache_dir``, ``$DESCENT_CACHE`` or ``~/.cache/descent_pyg``).
    """
    from descent_pyg.maps.sources import resolve_source

    cfg = cfg or MapConfig()
    src = resolve_source(icao, data_root)
    if use_cache:
        from descent_pyg.maps import cache

        hit = cache.load(src, cfg)
        if hit is not None:
            return hit
    field_ = build_airfield(src.icao, src.read(), cfg, src.airport)
    field_.source = str(src.path)
    if use_cache:
        from descent_pyg.maps import cache

        cache.save(field_, src, cfg)
    return field_

"""The airfield: repaired node graph, directed segment table, runways and SDF raster of one airport.

``load_airfield`` reads the shipped OSM map (or a user's Amelia ``semantic_graph.pkl``), repairs it
(:mod:`descent_pyg.maps.repair`), builds the directed segment graph (:mod:`descent_pyg.maps.segments`)
and the distance raster (:mod:`descent_pyg.maps.sdf`), and caches the arrays on disk
(:mod:`descent_pyg.maps.cache`).
"""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import List, Optional

import numpy as np

from descent_pyg.core.airports import Airport, get_airport
from descent_pyg.core.config import MapConfig
from descent_pyg.maps import cache
from descent_pyg.maps import runways as rw
from descent_pyg.maps.airfield_data import Airfield, Runway, SegmentTable, make_graph
from descent_pyg.maps.raw import NODE_HOLD_LINE

log = logging.getLogger(__name__)
__all__ = ["Airfield", "Runway", "SegmentTable", "build_airfield", "load_airfield", "make_graph", "make_runways"]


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
        hit = cache.load(src, cfg)
        if hit is not None:
            return hit
    field_ = build_airfield(src.icao, src.read(), cfg, src.airport)
    field_.source = str(src.path)
    if use_cache:
        cache.save(field_, src, cfg)
    return field_

"""On-disk cache of built airfields: one ``.npz`` of plain arrays per airport and source (no pickle).

The key hashes the source file bytes (and extra files such as limits.json), the airport frame and
fence, every :class:`MapConfig` field except ``cache_dir``, and :data:`CODE_VERSION`; a change to any
of them gives a new file name, and older files of the same airport and source kind are removed.
Files are written atomically (temporary file + ``os.replace``).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import os
import time
from pathlib import Path
from typing import Dict, Optional

import numpy as np

from descent_pyg.core.config import MapConfig
from descent_pyg.maps.airfield_data import Airfield, Runway, SegmentTable, make_graph
from descent_pyg.maps.sdf import SDFRaster

log = logging.getLogger(__name__)
CODE_VERSION = "maps-1"
_SEG_FIELDS = ("points", "local_points", "center", "heading", "length", "seg_type", "runway_id", "start_node",
               "end_node", "reverse", "succ")
_RUNWAY_LISTS = ("node_path", "segments_ab", "segments_ba")


def cache_dir(cfg: MapConfig) -> Path:
    """``cfg.cache_dir``, else ``$DESCENT_CACHE``, else ``~/.cache/descent_pyg``."""
    return Path(cfg.cache_dir or os.environ.get("DESCENT_CACHE") or Path.home() / ".cache" / "descent_pyg")


def cache_key(src: "object", cfg: MapConfig) -> str:
    """Hex digest over source bytes, frame, fence, map parameters and code version."""
    h = hashlib.sha256(CODE_VERSION.encode())
    for path in (src.path,) + tuple(src.extra):
        h.update(Path(path).read_bytes())
    h.update(np.asarray([src.airport.ref_lat, src.airport.ref_lon]).tobytes())
    for fence in src.airport.fences:
        h.update(np.ascontiguousarray(fence).tobytes())
    params = {k: v for k, v in dataclasses.asdict(cfg).items() if k != "cache_dir"}
    h.update(json.dumps(params, sort_keys=True).encode())
    return h.hexdigest()[:20]


def _file(src: "object", cfg: MapConfig, key: str) -> Path:
    return cache_dir(cfg) / f"{src.icao.lower()}_{src.kind}_{key}.npz"


def save(field_: Airfield, src: "object", cfg: MapConfig) -> Optional[Path]:
    """Write the airfield's arrays; an unwritable cache only logs a warning."""
    key = cache_key(src, cfg)
    out = _file(src, cfg, key)
    arrays: Dict[str, np.ndarray] = {f"seg_{k}": getattr(field_.segments, k) for k in _SEG_FIELDS}
    edges = np.asarray([(u, v, d["seg_type"]) for u, v, d in field_.graph.edges(data=True)], dtype=np.int64).reshape(-1, 3)
    arrays.update(node_xy=field_.node_xy, node_type=field_.node_type, graph_edges=edges, hold_line_xy=field_.hold_line_xy,
                  junction_xy=field_.junction_xy, sdf_grid=field_.sdf.grid, sdf_origin=field_.sdf.origin,
                  sdf_resolution=np.float64(field_.sdf.resolution),
                  repair_keys=np.asarray(list(field_.repairs), dtype=str),
                  repair_values=np.asarray(list(field_.repairs.values()), dtype=np.int64),
                  build_seconds=np.float64(field_.build_seconds))
    rws = field_.runways
    arrays.update(rw_name=np.asarray([r.name for r in rws], dtype=str), rw_heading=np.asarray([r.heading_ab for r in rws]),
                  rw_ends=np.asarray([np.stack([r.end_a, r.end_b]) for r in rws]).reshape(-1, 2, 2))
    for name in _RUNWAY_LISTS:
        lists = [getattr(r, name) for r in rws]
        arrays[f"rw_{name}"] = np.asarray([x for lst in lists for x in lst], dtype=np.int64)
        arrays[f"rw_{name}_len"] = np.asarray([len(lst) for lst in lists], dtype=np.int64)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_name(out.name + f".tmp{os.getpid()}.npz")
        np.savez(tmp, **arrays)
        os.replace(tmp, out)
        for old in out.parent.glob(f"{src.icao.lower()}_{src.kind}_*.npz"):
            if old != out:
                old.unlink(missing_ok=True)
    except OSError as exc:
        log.warning("cannot write map cache %s (%s)", out, exc)
        return None
    return out


def load(src: "object", cfg: MapConfig) -> Optional[Airfield]:
    """The cached airfield, or ``None`` when there is no current cache file (or it is unreadable)."""
    path = _file(src, cfg, cache_key(src, cfg))
    if not path.is_file():
        return None
    t0 = time.perf_counter()
    try:
        with np.load(path, allow_pickle=False) as z:
            a = {k: z[k] for k in z.files}
    except (OSError, ValueError, KeyError) as exc:
        log.warning("ignoring unreadable map cache %s (%s)", path, exc)
        return None
    seg = SegmentTable(**{k: a[f"seg_{k}"] for k in _SEG_FIELDS})
    lists = {}
    for name in _RUNWAY_LISTS:
        bounds = np.r_[0, np.cumsum(a[f"rw_{name}_len"])]
        lists[name] = [a[f"rw_{name}"][s:e].tolist() for s, e in zip(bounds[:-1], bounds[1:])]
    runways = [Runway(k, str(a["rw_name"][k]), a["rw_ends"][k, 0], a["rw_ends"][k, 1], lists["node_path"][k],
                      lists["segments_ab"][k], lists["segments_ba"][k], float(a["rw_heading"][k]))
               for k in range(len(a["rw_name"]))]
    e = a["graph_edges"]
    graph = make_graph(a["node_xy"], a["node_type"], e[:, :2], e[:, 2])
    repairs = {str(k): int(v) for k, v in zip(a["repair_keys"], a["repair_values"])}
    sdf = SDFRaster(a["sdf_grid"], a["sdf_origin"], float(a["sdf_resolution"]))
    field_ = Airfield(src.icao, src.airport, cfg, a["node_xy"], a["node_type"], graph, seg, runways, a["hold_line_xy"],
                      sdf, repairs, str(src.path), a["junction_xy"], float(time.perf_counter() - t0), True)
    return field_

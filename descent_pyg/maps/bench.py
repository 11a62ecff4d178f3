"""Timing of airfield builds (from OSM, no cache) and cached loads."""

from __future__ import annotations

import statistics
import tempfile
import time
from typing import Dict, Sequence

from descent_pyg.core.config import MapConfig


def bench_build(airports: Sequence[str], repeats: int = 3) -> Dict[str, Dict[str, float]]:
    """Median seconds per airport of a full build and of a cached load (temporary cache dir).

    Returns:
        ``{icao: {"build_s": median, "cached_s": median}, "all": {"build_s": sum of build medians}}``.
    """
    from descent_pyg.maps.airfield import load_airfield

    out: Dict[str, Dict[str, float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        cfg = MapConfig(cache_dir=tmp)
        for icao in airports:
            builds, loads = [], []
            for _ in range(repeats):
                t0 = time.perf_counter()
                load_airfield(icao, cfg=cfg, use_cache=False)
                builds.append(time.perf_counter() - t0)
            load_airfield(icao, cfg=cfg)
            for _ in range(repeats):
                t0 = time.perf_counter()
                load_airfield(icao, cfg=cfg)
                loads.append(time.perf_counter() - t0)
            out[icao] = {"build_s": statistics.median(builds), "cached_s": statistics.median(loads)}
    out["all"] = {"build_s": sum(v["build_s"] for v in out.values())}
    return out

"""Summary statistics of an airfield's Potential Reachable Sets (for ``descent maps stats``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Dict, Optional

import numpy as np

from descent_pyg.core.config import SamplerConfig
from descent_pyg.sampling.prs import PRSTable, load_prs


def set_lengths(prs: PRSTable, length: np.ndarray) -> np.ndarray:
    """Total length (m) of every segment's set: the sum of its members' lengths (directed rows).

    Shapes:
        length ``[N]`` -> ``[N]``.
    """
    per_entry = np.asarray(length, dtype=np.float64)[prs.indices]
    return np.add.reduceat(per_entry, prs.indptr[:-1]) if len(per_entry) else np.zeros(prs.num_segments)


def prs_stats(af: Any, cfg: SamplerConfig, cache_dir: Optional[Path] = None, use_cache: bool = True) -> Dict[str, Any]:
    """PRS set-size statistics of one airfield.

    Args:
        af: The airfield.
        cfg: Sampler configuration.
        cache_dir: PRS cache directory (default: next to the maps cache).
        use_cache: False rebuilds without touching the cache.

    Returns:
        ``{mean, median, p95, max}`` of the set sizes (segments), ``fraction_of_map`` (mean size / N),
        ``precompute_seconds`` (time of the build, also when read from cache), ``reach_m_median``
        (median total length of a set, m), ``num_segments`` and ``cached``.
    """
    prs = load_prs(af, cfg, cache_dir=cache_dir, use_cache=use_cache)
    sizes = prs.sizes()
    n = max(prs.num_segments, 1)
    return {
        "mean": round(float(sizes.mean()), 2),
        "median": float(np.median(sizes)),
        "p95": float(np.percentile(sizes, 95)),
        "max": int(sizes.max()),
        "fraction_of_map": round(float(sizes.mean()) / n, 4),
        "precompute_seconds": round(prs.build_seconds, 4),
        "reach_m_median": round(float(np.median(set_lengths(prs, af.segments.length))), 1),
        "num_segments": prs.num_segments,
        "cached": prs.cached,
    }

"""PRS benchmark: precompute time per airport (no cache) and per-focal-agent lookup time.

Run: ``python -m descent_pyg.sampling.bench --airports all --agents 10000`` (prints one JSON object).
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any, Dict, List, Optional, Sequence

import numpy as np

from descent_pyg.core.airports import parse_airports
from descent_pyg.core.config import SamplerConfig
from descent_pyg.maps.airfield import load_airfield
from descent_pyg.sampling.association import current_segments
from descent_pyg.sampling.prs import compute_prs
from descent_pyg.sampling.samplers import PRSSampler


def random_agents(table: Any, num: int, rng: np.random.Generator, noise_m: float = 5.0) -> tuple:
    """Agents near random segment centres with near-matching yaw.

    Shapes:
        -> pos ``[num, 2]``, yaw ``[num]``.
    """
    seg = rng.integers(0, len(table.seg_type), size=num)
    pos = table.center[seg] + rng.normal(0.0, noise_m, size=(num, 2))
    yaw = table.heading[seg] + rng.normal(0.0, 0.2, size=num)
    return pos, yaw


def _median_us(fn: Any, args: Sequence[tuple]) -> float:
    times = np.empty(len(args))
    for i, a in enumerate(args):
        t0 = time.perf_counter()
        fn(*a)
        times[i] = time.perf_counter() - t0
    return float(np.median(times) * 1e6)


def bench_airport(af: Any, cfg: SamplerConfig, agents: int, repeats: int, seed: int) -> Dict[str, Any]:
    """Precompute seconds (median of ``repeats``) and lookup micro-seconds for one airfield."""
    seg = af.segments
    builds = [compute_prs(seg.succ, seg.seg_type, seg.runway_id, cfg) for _ in range(repeats)]
    prs = builds[-1]
    sampler = PRSSampler(af, cfg, prs=prs)
    pos, yaw = random_agents(seg, agents, np.random.default_rng(seed))
    t0 = time.perf_counter()
    cur = current_segments(seg, pos, yaw, cfg)
    batch_us = (time.perf_counter() - t0) / agents * 1e6
    return {
        "num_segments": prs.num_segments,
        "precompute_s": round(float(np.median([b.build_seconds for b in builds])), 4),
        "lookup_us_median": round(_median_us(prs.row, [(int(c),) for c in cur]), 2),
        "sample_us_median": round(_median_us(sampler.sample, [(pos[i : i + 1], yaw[i : i + 1], 0, False) for i in range(agents)]), 1),
        "assoc_batch_us_per_agent": round(batch_us, 2),
        "mean_set_size": round(float(prs.sizes().mean()), 1),
    }


def bench_prs(airports: Sequence[str], agents: int = 10_000, repeats: int = 1, seed: int = 0,
              cfg: Optional[SamplerConfig] = None) -> Dict[str, Any]:
    """Benchmark the PRS layer on several airports.

    Args:
        airports: ICAO codes (shipped maps; the map build itself is cached and not timed).
        agents: Random focal agents per airport for the lookup timings.
        repeats: Precompute runs per airport (median reported).
        seed: RNG seed of the random agents.
        cfg: Sampler configuration (default: paper defaults).

    Returns:
        ``{"airports": {icao: {...}}, "precompute_total_s": float, "lookup_us_median_max": float}``;
        ``lookup_us`` is the CSR row of a known current segment, ``sample_us`` the whole
        ``PRSSampler.sample`` for one focal agent (association + lookup).
    """
    cfg = cfg or SamplerConfig()
    per = {icao: bench_airport(load_airfield(icao), cfg, agents, repeats, seed) for icao in airports}
    return {
        "airports": per,
        "precompute_total_s": round(sum(r["precompute_s"] for r in per.values()), 3),
        "lookup_us_median_max": max(r["lookup_us_median"] for r in per.values()),
        "sample_us_median_max": max(r["sample_us_median"] for r in per.values()),
    }


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--airports", default="all", help="comma-separated ICAO codes or 'all'")
    parser.add_argument("--agents", type=int, default=10_000)
    parser.add_argument("--repeats", type=int, default=1)
    args = parser.parse_args(argv)
    print(json.dumps(bench_prs(parse_airports(args.airports), args.agents, args.repeats)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

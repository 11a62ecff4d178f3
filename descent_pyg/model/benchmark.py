"""Small timing helpers for the model benchmarks (``tools/bench_model.py``)."""

from __future__ import annotations

import statistics
import time
from typing import Callable, Dict


def time_calls(fn: Callable[[], object], repeats: int = 10, warmup: int = 2) -> Dict[str, float]:
    """Run ``fn`` ``warmup`` times untimed, then ``repeats`` times; wall-clock statistics in milliseconds."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append((time.perf_counter() - start) * 1e3)
    return {"median_ms": statistics.median(times), "min_ms": min(times), "max_ms": max(times), "repeats": float(repeats)}

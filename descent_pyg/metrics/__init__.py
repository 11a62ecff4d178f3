"""Trajectory metrics (AMELIA_FORMAT.md §6): minADE / minFDE at 20 s and 50 s, miss rate, accumulator."""

from descent_pyg.metrics.accumulator import MetricAccumulator
from descent_pyg.metrics.displacement import (
    DEFAULT_MISS_THRESHOLD_M, VARIANTS, compute_metrics, min_ade, min_fde, miss_rate, step_errors,
)

__all__ = ["MetricAccumulator", "DEFAULT_MISS_THRESHOLD_M", "VARIANTS", "compute_metrics", "min_ade", "min_fde",
           "miss_rate", "step_errors"]

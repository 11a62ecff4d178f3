"""Trajectory metrics (docs/format.md §6): minADE / minFDE at 20 s and 50 s, miss rate, accumulator,
manoeuvre classes and airport operations, the lateral hit and the mode confidences' ranking and calibration."""

from descent_pyg.metrics.accumulator import (
    BREAKDOWNS, BY_CLASS, BY_FILE, BY_OPERATION, TURNING_BY_OPERATION, MetricAccumulator,
)
from descent_pyg.metrics.confidence import confidence_measures
from descent_pyg.metrics.displacement import (
    DEFAULT_MISS_THRESHOLD_M, VARIANTS, compute_metrics, last_valid_step, min_ade, min_fde, miss_rate, step_errors,
)
from descent_pyg.metrics.manoeuvre import MANOEUVRES, classify_manoeuvre, lateral_hit, manoeuvre_names
from descent_pyg.metrics.operation import OPERATIONS, classify_operation, operation_names

__all__ = ["BREAKDOWNS", "BY_CLASS", "BY_FILE", "BY_OPERATION", "MANOEUVRES", "MetricAccumulator", "OPERATIONS", "TURNING_BY_OPERATION",
           "DEFAULT_MISS_THRESHOLD_M", "VARIANTS", "classify_manoeuvre", "classify_operation", "operation_names",
           "compute_metrics", "confidence_measures", "last_valid_step", "lateral_hit", "manoeuvre_names", "min_ade", "min_fde", "miss_rate",
           "step_errors"]

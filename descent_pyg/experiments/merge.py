"""Collect the runs' ``result.json`` files into one results file (the one committed under ``docs/results/``).

The merged file::

    {"runs": {run id: {"spec", "status", "epochs_planned", "commit", "data_root", "wall_seconds",
                       "predictors": {name: {"results": {airport: {strategy: {metric, "by_manoeuvre"}}},
                                             "scenes": {airport: {strategy: {"set": digest, <metric>: [N],
                                                                             "segments_mean", "agents_mean"}}}}}}},
     "scene_sets": {digest: {"airport", "strategy", "keys": [N], "manoeuvre": [N]}},
     "coverage": {airport: {sampler: {...}}}}

A scene set (the ordered test scenes of one airport and focal strategy) is stored once however many runs
were scored on it, so the file stays small enough to commit.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Dict

from descent_pyg.core.errors import DescentInputError
from descent_pyg.experiments.runner import RESULT_FILE
from descent_pyg.training.scene_values import SCENE_METRICS, keys_digest

COVERAGE_FILE = "coverage.json"


def _compact_scenes(scenes: Dict, sets: Dict) -> Dict:
    out: Dict = {}
    for icao, by_strategy in scenes.items():
        for strategy, row in by_strategy.items():
            digest = keys_digest(row["keys"])
            sets.setdefault(digest, {"airport": icao, "strategy": strategy, "keys": row["keys"], "manoeuvre": row["manoeuvre"]})
            n = max(len(row["keys"]), 1)
            out.setdefault(icao, {})[strategy] = {
                "set": digest, **{m: row[m] for m in SCENE_METRICS if m in row},
                "segments_mean": round(sum(row["segments"]) / n, 2), "agents_mean": round(sum(row["agents"]) / n, 2)}
    return out


def _compact_results(results: Dict) -> Dict:
    """Aggregate metrics with only the manoeuvre breakdown (the run's own ``result.json`` keeps the others), and
    without the pooled ``all`` entry of a single-airport evaluation (it repeats that airport)."""
    airports = [a for a in results if a != "all"]
    keep = airports if len(airports) == 1 else list(results)
    return {a: {strategy: {k: v for k, v in node.items() if not isinstance(v, dict) or k == "by_manoeuvre"}
                for strategy, node in results[a].items()} for a in keep}


def merge_runs(out: Path) -> Dict:
    """Every ``<out>/runs/*/result.json`` (and ``<out>/coverage.json``) as one results dict.

    Raises:
        DescentInputError: when ``out`` holds no run result, or a result file cannot be read.
    """
    runs, sets = {}, {}
    paths = sorted((Path(out) / "runs").glob(f"*/{RESULT_FILE}"))
    if not paths:
        raise DescentInputError(f"no run results (runs/*/{RESULT_FILE}) under this folder", file=out)
    for path in paths:
        try:
            result = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise DescentInputError(f"cannot read run result ({exc})", file=path) from None
        predictors = {name: {"results": _compact_results(p["results"]), "scenes": _compact_scenes(p["scenes"], sets)}
                      for name, p in result["predictors"].items()}
        runs[result["spec"]["run_id"]] = {**{k: v for k, v in result.items() if k != "predictors"}, "predictors": predictors}
    merged: Dict = {"runs": runs, "scene_sets": sets}
    coverage = Path(out) / COVERAGE_FILE
    if coverage.is_file():
        merged["coverage"] = json.loads(coverage.read_text())
    return merged


def write_results(merged: Dict, path: Path) -> Path:
    """Write the merged results (compact JSON, sorted keys, so an unchanged merge gives the same bytes)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(merged, sort_keys=True, separators=(",", ":")) + "\n")
    tmp.replace(path)
    return path

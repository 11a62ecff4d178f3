"""One run of the experiment grid: train (resuming after a kill) to the fixed epoch count, then score on the
test split with the per-scene values kept, and write ``<out>/runs/<run id>/result.json``.

A run folder holds the trainer's ``last.pt`` / ``best.pt`` / ``log.jsonl`` and, once scored, ``result.json``:
``{"spec", "status", "predictors": {name: {"results", "scenes"}}}`` (:func:`run_one`). Checkpoints stay in the
run folder; only ``result.json`` files are merged into the committed results.
"""

from __future__ import annotations

import json
import logging
import statistics
import subprocess
import time
from dataclasses import asdict, replace
from pathlib import Path
from typing import Dict, List, Mapping, Optional

from descent_pyg.baselines import ConstantVelocity, MapFollowing
from descent_pyg.core.config import Config, load_config
from descent_pyg.data.dataset import AmeliaSceneDataset
from descent_pyg.experiments.grid import EVAL_MAX_TEST_SCENES, RunSpec, base_config_path
from descent_pyg.training.evaluate import evaluate_predictors, model_from_checkpoint
from descent_pyg.training.run import run_training
from descent_pyg.training.scene_values import SceneValues

log = logging.getLogger(__name__)

STRATEGIES = ("random", "critical")
RESULT_FILE = "result.json"
# Breakdowns kept in result.json (the per-hour breakdown is left out: it is large and read from the run itself)
KEPT_BREAKDOWNS = ("by_manoeuvre", "by_operation", "turning_by_operation")


def run_dir(out: Path, spec: RunSpec) -> Path:
    return out / "runs" / spec.run_id


def run_config(spec: RunSpec, data_root: Path, out: Path, epochs: int, extra: Optional[Mapping[str, object]] = None) -> Config:
    """The base config with the run's overrides (data root, airports, output folder, seed, epochs, cell), then
    ``extra`` (the same further keys for every run of a grid, e.g. a smaller batch)."""
    return load_config(base_config_path(), {**spec.config_overrides(data_root, run_dir(out, spec), epochs), **(extra or {})})


def read_log(path: Path) -> List[Dict]:
    """The trainer's epoch records (``log.jsonl``), oldest first; empty when absent."""
    if not path.is_file():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def training_status(records: List[Dict], epochs: int, min_lr: float) -> Dict[str, object]:
    """How a run's training ended, from its epoch records.

    Returns:
        ``{"epochs": n, "ended": "completed" | "lr floor" | "stopped", "best_epoch", "best_val_loss", "final_lr",
        "train_samples_per_s" (median over epochs), "train_seconds" (sum), "curve" (epoch, lr, train and validation
        loss of every epoch)}``.
    """
    if not records:
        return {"epochs": 0, "ended": "not started"}
    last = records[-1]
    n = int(last["epoch"])
    ended = "completed" if n >= epochs else ("lr floor" if last["lr"] <= min_lr * (1 + 1e-6) else "stopped")
    best = min(records, key=lambda r: r["val/loss"])
    rates = [r["train_samples"] / r["train_seconds"] for r in records if r.get("train_seconds")]
    return {"epochs": n, "ended": ended, "best_epoch": int(best["epoch"]), "best_val_loss": round(best["val/loss"], 4),
            "final_lr": last["lr"], "train_samples_per_s": round(statistics.median(rates), 2) if rates else None,
            "train_seconds": round(sum(r.get("train_seconds", r["seconds"]) for r in records), 1),
            "curve": [{k: r[k] for k in ("epoch", "lr", "train/loss", "val/loss") if k in r} for r in records]}


def _trim(results: Mapping) -> Dict:
    """Evaluation results without the large breakdowns (see :data:`KEPT_BREAKDOWNS`)."""
    out: Dict = {}
    for icao, by_strategy in results.items():
        out[icao] = {}
        for strategy, node in by_strategy.items():
            out[icao][strategy] = {k: v for k, v in node.items() if not isinstance(v, dict) or k in KEPT_BREAKDOWNS
                                   or k == "nan_excluded"}
    return out


def source_commit() -> str:
    """The git commit of the package's checkout, or ``"unknown"`` outside one."""
    try:
        proc = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=Path(__file__).resolve().parent,
                              capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return proc.stdout.strip() if proc.returncode == 0 and proc.stdout.strip() else "unknown"


def score(predictors: Mapping, cfg: Config, data_root: Path, airports: List[str]) -> Dict[str, Dict]:
    """``{name: {"results", "scenes"}}`` of each predictor on the test split, random and critical focal agents
    (the seeded subset of :data:`~descent_pyg.experiments.grid.EVAL_MAX_TEST_SCENES` scenes per airport, whatever
    the config the model was trained with says)."""
    cfg = replace(cfg, data=replace(cfg.data, max_test_scenes=EVAL_MAX_TEST_SCENES))
    values = {name: SceneValues() for name in predictors}
    results = evaluate_predictors(predictors, cfg, data_root, airports, STRATEGIES, "test", scene_values=values)
    return {name: {"results": _trim(results[name]), "scenes": values[name].to_dict()} for name in predictors}


def run_one(spec: RunSpec, data_root: Path, out: Path, epochs: int, force: bool = False,
            extra: Optional[Mapping[str, object]] = None) -> Dict:
    """Train (unless done) and score one run; writes and returns its ``result.json``.

    A run whose ``result.json`` exists for the same epoch count is returned as it is unless ``force``. A killed run
    continues from its ``last.pt``: the trainer restores the optimiser, schedule and epoch, so the finished model
    is the one an uninterrupted run would give up to data-loader order. ``extra``: further config keys
    (:func:`run_config`), recorded in the result.
    """
    folder = run_dir(out, spec)
    result_path = folder / RESULT_FILE
    if result_path.is_file() and not force:
        done = json.loads(result_path.read_text())
        same = (done.get("epochs_planned"), done.get("extra_overrides", {}), done.get("max_test_scenes"))
        if same == (epochs, dict(extra or {}), EVAL_MAX_TEST_SCENES):
            return done
    t0 = time.perf_counter()
    cfg = run_config(spec, data_root, out, epochs, extra)
    folder.mkdir(parents=True, exist_ok=True)
    if spec.is_baseline:
        airfields = AmeliaSceneDataset(cfg, "test", data_root=data_root, airports=list(spec.test_airports)).airfields()
        predictors = {"constant_velocity": ConstantVelocity(cfg.scenes.fut_len),
                      "map_following": MapFollowing(airfields, cfg.model.num_modes, cfg.sampler, cfg.scenes.fut_len)}
        status: Dict[str, object] = {"ended": "scored (no training)"}
    else:
        run_training(cfg, resume=True)
        status = training_status(read_log(folder / "log.jsonl"), epochs, cfg.train.min_lr)
        model, cfg = model_from_checkpoint(folder / "best.pt")
        predictors = {"descent": model}
    scored = score(predictors, cfg, data_root, list(spec.test_airports))
    result = {"spec": {**asdict(spec), "run_id": spec.run_id, "overrides": dict(spec.overrides)},
              "epochs_planned": epochs, "extra_overrides": dict(extra or {}), "max_test_scenes": EVAL_MAX_TEST_SCENES,
              "status": status, "commit": source_commit(), "data_root": str(data_root),
              "wall_seconds": round(time.perf_counter() - t0, 1), "predictors": scored}
    tmp = result_path.with_suffix(".tmp")
    tmp.write_text(json.dumps(result, sort_keys=True))
    tmp.replace(result_path)
    log.info("%s: %s", spec.run_id, status)
    return result

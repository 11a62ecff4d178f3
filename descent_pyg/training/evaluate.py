"""Evaluation under the Amelia protocol: minADE/minFDE at 20 s and 50 s (k modes), miss rate, off-map
rate, lateral hit and the topology measures (branch hit, mode diversity), per airport and focal strategy and
broken down by manoeuvre class (:mod:`descent_pyg.metrics.manoeuvre`: turning, starting, stationary,
straight), by operation (:mod:`descent_pyg.metrics.operation`: take-off, landing, standing, taxiing; all
scenes and the turning ones) and by track file (one hour each: a runway configuration that training never saw
shows as the hours it is in use); markdown + JSON reports and an exportable prediction file.

Any *predictor* (a callable ``batch -> {"loc": [B, k, F, 3], "logits": [B, k], ...}`` in the focal frame)
can be scored: the DESCENT model and the baselines go through the same code.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, List, Mapping, Optional, Sequence

import numpy as np
import torch
from torch_geometric.loader import DataLoader

from descent_pyg.core import keys as K
from descent_pyg.core.config import Config
from descent_pyg.core.errors import DescentInputError
from descent_pyg.core.geometry_t import to_world_t
from descent_pyg.data.amelia_csv import natural_key
from descent_pyg.data.dataset import AmeliaSceneDataset
from descent_pyg.losses import RasterSet
from descent_pyg.metrics import (
    BREAKDOWNS, BY_CLASS, BY_FILE, BY_OPERATION, MANOEUVRES, OPERATIONS, TURNING_BY_OPERATION, MetricAccumulator,
    classify_manoeuvre, classify_operation, compute_metrics, confidence_measures, lateral_hit, manoeuvre_names,
    operation_names,
)
from descent_pyg.metrics.confidence import MEASURES as CONFIDENCE_MEASURES
from descent_pyg.training.checkpoints import load_checkpoint
from descent_pyg.training.run import build_model, raster_set
from descent_pyg.training.scene_values import SceneValues, per_scene
from descent_pyg.training.step import batch_airport_index, focal_targets
from descent_pyg.training.topology import TopologyScorer

log = logging.getLogger(__name__)

Predictor = Callable[[object], Dict[str, torch.Tensor]]
OFF_MAP_M = 20.0
EXPORT_KEYS = ("loc", "var", "probs", "gt", "mask", "hist", "hist_mask", "focal_pos", "focal_yaw")


@dataclass
class Collected:
    """Predictions kept for export and pictures."""

    arrays: Dict[str, List[np.ndarray]] = field(default_factory=lambda: {k: [] for k in EXPORT_KEYS})
    meta: Dict[str, List] = field(default_factory=lambda: {"airport": [], "file": [], "frame": [], "agent_id": [], "focal": [],
                                                           "manoeuvre": [], "operation": []})

    def add(self, out: Mapping[str, torch.Tensor], gt: torch.Tensor, mask: torch.Tensor, batch, strategy: str,
            manoeuvre: Sequence[str], operation: Sequence[str]) -> None:
        loc = out["loc"]
        var = out.get("var", torch.zeros_like(loc))
        agent = batch[K.AGENT]
        vals = {"loc": loc, "var": var, "probs": torch.softmax(out["logits"], -1), "gt": gt, "mask": mask,
                "hist": agent.hist[agent.focal][..., :2], "hist_mask": agent.hist_mask[agent.focal],
                "focal_pos": out["focal_pos"], "focal_yaw": out["focal_yaw"]}
        for k in EXPORT_KEYS:
            self.arrays[k].append(vals[k].detach().cpu().numpy())
        for k in ("airport", "file", "frame", "agent_id"):
            self.meta[k].extend(per_scene(batch, k))
        self.meta["focal"].extend([strategy] * loc.shape[0])
        self.meta["manoeuvre"].extend(manoeuvre)
        self.meta["operation"].extend(operation)

    def save_npz(self, path: Path) -> None:
        """Arrays: loc/var ``[N, k, F, 3]`` (focal frame: x, y m; z normalised), probs ``[N, k]``, gt ``[N, F, 3]``,
        mask ``[N, F]`` ([ORG] steps), hist ``[N, H, 2]`` (the focal agent's history x, y in its frame, m) and
        hist_mask ``[N, H]``, focal_pos ``[N, 2]`` (m, x north / y east), focal_yaw ``[N]`` (rad),
        airport/csv_file/focal/manoeuvre/operation ``[N]`` str, frame (Frame value at the last history step)/agent_id ``[N]`` int."""
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = {k: np.concatenate(v) if v else np.zeros(0) for k, v in self.arrays.items()}
        meta = {"airport": np.array(self.meta["airport"], dtype=str), "csv_file": np.array(self.meta["file"], dtype=str),
                "focal": np.array(self.meta["focal"], dtype=str), "manoeuvre": np.array(self.meta["manoeuvre"], dtype=str),
                "operation": np.array(self.meta["operation"], dtype=str),
                "frame": np.array(self.meta["frame"], dtype=np.int64),
                "agent_id": np.array(self.meta["agent_id"], dtype=np.int64)}
        np.savez_compressed(path, **arrays, **meta)


def off_map_fraction(out: Mapping[str, torch.Tensor], rasters: RasterSet, airport_idx: torch.Tensor) -> torch.Tensor:
    """Per sample: share of predicted points (all modes, all steps) farther than 20 m from any segment. ``-> [B]``."""
    loc = out["loc"][..., :2]  # [B, k, F, 2]
    b = loc.shape[0]
    world = to_world_t(loc.reshape(b, -1, 2), out["focal_pos"], out["focal_yaw"])  # [B, kF, 2]
    dist, has = rasters(world, airport_idx)
    frac = (dist > OFF_MAP_M).to(loc.dtype).mean(-1)
    return torch.where(has, frac, torch.full_like(frac, float("nan")))


@torch.no_grad()
def score(predictor: Predictor, dataset: AmeliaSceneDataset, strategy: str, acc: MetricAccumulator,
          batch_size: int = 64, collect: Optional[Collected] = None) -> None:
    """Run ``predictor`` over ``dataset`` and add every metric to ``acc``, per manoeuvre class and operation too."""
    score_all({"_": predictor}, dataset, strategy, {"_": acc}, batch_size, {"_": collect} if collect else None)


@torch.no_grad()
def score_all(predictors: Mapping[str, Predictor], dataset: AmeliaSceneDataset, strategy: str,
              accs: Mapping[str, MetricAccumulator], batch_size: int = 64,
              collect: Optional[Mapping[str, Collected]] = None,
              scene_values: Optional[Mapping[str, SceneValues]] = None) -> None:
    """:func:`score` for several predictors on one pass over ``dataset``: each batch is built once and given to
    every predictor in turn (predictors read the batch and do not change it). ``scene_values`` keeps the
    per-scene values of the predictors it names (for paired comparisons)."""
    rasters = raster_set(dataset.airfields(), dataset.airports)
    topology = TopologyScorer(dataset.airfields(), dataset.cfg.sampler)
    for batch in DataLoader(dataset, batch_size=batch_size, shuffle=False):
        gt, mask = focal_targets(batch)
        airports = [batch.airport] * gt.shape[0] if isinstance(batch.airport, str) else list(batch.airport)
        agent = batch[K.AGENT]
        speed = agent.hist[agent.focal][:, -1, 3]
        classes = manoeuvre_names(classify_manoeuvre(gt, mask, speed))
        operations = operation_names(classify_operation(gt, mask, speed))
        breakdowns = {BY_OPERATION: operations,
                      TURNING_BY_OPERATION: [op if c == "turning" else "" for c, op in zip(classes, operations)],
                      BY_FILE: [Path(f).stem for f in per_scene(batch, "file")]}
        airport_idx = batch_airport_index(batch, dataset.airports, gt.device)
        for name, predictor in predictors.items():
            out = predictor(batch)
            values = compute_metrics(out["loc"], gt, mask)
            values["off_map"] = off_map_fraction(out, rasters, airport_idx)
            values["lateral_hit"] = lateral_hit(out["loc"], gt, mask)
            values.update(confidence_measures(out["loc"], torch.softmax(out["logits"], -1), gt, mask))
            values.update(topology(out, gt, mask, airports))
            accs[name].update(values, airports, strategy, classes, breakdowns)
            if collect is not None and collect.get(name) is not None:
                collect[name].add(out, gt, mask, batch, strategy, classes, operations)
            if scene_values is not None and scene_values.get(name) is not None:
                scene_values[name].add(values, batch, strategy, airports, classes)


# Settings whose default changed after checkpoints were written without them: (section, key) -> the value that
# reproduces those checkpoints (what the data pipeline built and the modules they hold).
BEFORE_KEYS = {
    ("routes", "reach_brake_mps2"): None,  # before branch reachability: every branch enumerated
    ("routes", "branch_speed_floor_mps"): 0.0,  # before the branch speed floor: branch lengths by the agent's own speed
    ("routes", "reverse_routes"): 0,  # before the pushback's paths behind the agent: forward paths only
    ("model", "route_flow"): False,  # before the route-flow embedding
    ("model", "route_goals"): False,  # before the goal head (default true since 2026-12-21)
    ("model", "goal_lateral_weight"): 1.0,  # before the lateral weight of the goal selection: plain distances
    ("model", "goal_point_features"): False,  # before the goals' own features: scored from their route's token
    ("model", "goal_miss_penalty_m"): 0.0,  # before the goal selection's lateral-miss penalty
    ("model", "goal_prune"): 64,  # before the selection chose from more goals (with the miss penalty)
    ("model", "goal_max_arc_m"): None,  # before goals past the route's end: the bins stopped at its last point
}


def checkpoint_config(raw: dict, source: str) -> Config:
    """The :class:`Config` a checkpoint was trained with. Keys it lacks take today's defaults, except those of
    ``BEFORE_KEYS``, which take the value of the time before they existed, so its figures reproduce and its
    state dict fits. The checkpoint's own dict is not changed."""
    raw = dict(raw)
    for (section, key), value in BEFORE_KEYS.items():
        part = raw.get(section)
        if isinstance(part, dict) and key not in part:
            raw[section] = {**part, key: value}
    return Config.from_dict(raw, source=source)


def model_from_checkpoint(path: Path) -> tuple:
    """``(model in eval mode, Config)`` from a checkpoint alone (no config file needed; NaN/inf weights and config
    values are refused by :func:`~descent_pyg.training.checkpoints.load_checkpoint` and :class:`Config`)."""
    ckpt = load_checkpoint(path)
    cfg = checkpoint_config(ckpt["config"], source=str(path))
    model = build_model(cfg)
    try:
        model.load_state_dict(ckpt["model"])
    except (RuntimeError, TypeError, AttributeError) as exc:  # missing/unexpected keys, shape mismatch, non-dict
        raise DescentInputError(f"weights do not fit the model of its config ({exc})", file=path, field="model") from None
    return model.eval(), cfg


def evaluate_predictor(predictor: Predictor, cfg: Config, data_root: Path, airports: Sequence[str],
                       strategies: Sequence[str], split: str = "test", collect: Optional[Collected] = None,
                       batch_size: int = 64) -> Dict:
    """Metrics of one predictor (plus airport ``all``)::

        {airport: {strategy: {metric: value, "count": n, "junction_scenes": n, "nan_excluded": {metric: n},
                              "by_manoeuvre": {class: {metric: value, "count": n, "junction_scenes": n, ...}}}}}
    """
    return evaluate_predictors({"_": predictor}, cfg, data_root, airports, strategies, split,
                               {"_": collect} if collect else None, batch_size)["_"]


def evaluate_predictors(predictors: Mapping[str, Predictor], cfg: Config, data_root: Path, airports: Sequence[str],
                        strategies: Sequence[str], split: str = "test",
                        collect: Optional[Mapping[str, Collected]] = None, batch_size: int = 64,
                        scene_values: Optional[Mapping[str, SceneValues]] = None) -> Dict[str, Dict]:
    """:func:`evaluate_predictor` of several predictors on the same scenes, each scene built once:
    ``{name: metrics}``; ``collect`` gathers the outputs of the predictors it names, ``scene_values`` their
    per-scene values."""
    accs = {name: MetricAccumulator() for name in predictors}
    for strategy in strategies:
        ds = AmeliaSceneDataset(cfg, split, data_root=data_root, airports=airports, focal=strategy)
        score_all(predictors, ds, strategy, accs, batch_size, collect, scene_values)
    out = {}
    for name, acc in accs.items():
        results = out[name] = acc.compute()
        for by_strategy in results.values():
            for node in by_strategy.values():
                for n in [node, *(child for b in BREAKDOWNS for child in node.get(b, {}).values())]:
                    n["junction_scenes"] = n["count"] - n["nan_excluded"].get("branch_hit", n["count"])
    return out


HEADLINE = (("xy_2d/ade@20", "mADE@20"), ("xy_2d/fde@20", "mFDE@20"), ("xy_2d/ade@50", "mADE@50"),
            ("xy_2d/fde@50", "mFDE@50"), ("amelia_xyz/ade@50", "mADE@50 (xyz)"), ("amelia_xyz/fde@50", "mFDE@50 (xyz)"),
            ("miss@50", "miss@50"), ("off_map", "off-map"), ("lateral_hit", "lateral hit"), ("branch_hit", "branch hit"),
            ("mode_diversity", "mode diversity"), ("best_mode_prob", "P(best mode)"), ("top1_is_best", "top-1 is best"),
            ("top1_prob", "top-1 probability"), ("best_mode_nll", "best-mode NLL"))
RATES = ("miss@50", "off_map", "lateral_hit", "branch_hit", "mode_diversity") + CONFIDENCE_MEASURES


def _cell(node: Mapping, key: str) -> str:
    v = node.get(key)
    return "–" if v is None or v != v else (f"{v:.3f}" if key in RATES else f"{v:.1f}")


def markdown_table(results: Mapping, strategies: Sequence[str], title: str = "") -> str:
    """Paper layout: one column per airport, one row per (strategy, metric); metres except rates."""
    airports = [a for a in results if a != "all"] + (["all"] if "all" in results else [])
    lines = [f"**{title}**", ""] if title else []
    lines += ["| focal | metric | " + " | ".join(airports) + " |", "|---|---|" + "---|" * len(airports)]
    for strategy in strategies:
        for key, label in HEADLINE:
            cells = [_cell(results.get(a, {}).get(strategy, {}), key) for a in airports]
            lines.append(f"| {strategy} | {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def breakdown_table(results: Mapping, strategies: Sequence[str], breakdown: str, names: Sequence[str], column: str,
                    airport: str = "all", title: str = "", total: bool = True) -> str:
    """One row per (strategy, label of ``breakdown``) of ``airport``, in the order of ``names``: scene and junction
    counts, then every headline metric; ``total`` adds the strategy's row over all scenes."""
    lines = [f"**{title}**", ""] if title else []
    lines += [f"| focal | {column} | scenes | junction scenes | " + " | ".join(label for _, label in HEADLINE) + " |",
              "|---|---|---|---|" + "---|" * len(HEADLINE)]
    for strategy in strategies:
        node = results.get(airport, {}).get(strategy, {})
        rows = [(name, node.get(breakdown, {}).get(name, {})) for name in names] + ([("all", node)] if total else [])
        for name, n in rows:
            counts = f"{n.get('count', 0)} | {n.get('junction_scenes', 0)}"
            lines.append(f"| {strategy} | {name} | {counts} | " + " | ".join(_cell(n, key) for key, _ in HEADLINE) + " |")
    return "\n".join(lines) + "\n"


def manoeuvre_table(results: Mapping, strategies: Sequence[str], airport: str = "all", title: str = "") -> str:
    """One row per (strategy, manoeuvre class) of ``airport``: scene and junction counts, then every headline metric."""
    return breakdown_table(results, strategies, BY_CLASS, MANOEUVRES, "manoeuvre", airport, title)


def turning_operation_table(results: Mapping, strategies: Sequence[str], airport: str = "all", title: str = "") -> str:
    """The turning scenes of ``airport`` by operation (take-off, landing, standing, taxiing), one row each."""
    return breakdown_table(results, strategies, TURNING_BY_OPERATION, OPERATIONS, "turning scenes by operation",
                           airport, title, total=False)


def file_table(results: Mapping, strategies: Sequence[str], airport: str = "all", title: str = "") -> str:
    """One row per (strategy, track file) of ``airport``, files in natural order (``KMDW_2`` before ``KMDW_10``)."""
    names = {f for strategy in strategies for f in results.get(airport, {}).get(strategy, {}).get(BY_FILE, {})}
    return breakdown_table(results, strategies, BY_FILE, sorted(names, key=natural_key), "track file", airport, title)

"""Benchmark experiments on simulated traffic (issue 7): the sampler ablation, joint multi-airport training
and leave-one-airport-out, each trained with a CPU-scale config and scored with the Amelia protocol against
the two baselines. Every run writes ``<out>/<name>/`` (checkpoints, ``log.jsonl``) and a ``results.json``.
"""

from __future__ import annotations

import fcntl
import json
import logging
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import torch

from descent_pyg.baselines import ConstantVelocity, MapFollowing
from descent_pyg.core.airports import AIRPORTS
from descent_pyg.core.config import Config, load_config
from descent_pyg.core.config_files import config_path
from descent_pyg.core.geometry_t import to_world_t
from descent_pyg.core.keys import AGENT, SEGMENT
from descent_pyg.data.dataset import AmeliaSceneDataset
from descent_pyg.training.evaluate import evaluate_predictor, evaluate_predictors, model_from_checkpoint
from descent_pyg.training.run import run_training

log = logging.getLogger(__name__)

ABLATION_AIRPORTS = ("KBOS", "KSFO", "PANC")
SAMPLER_NAMES = ("prs", "radius", "topk")


def ablation_config(sampler: str) -> Path:
    """The shipped ``cpu/ablation_<sampler>.yaml``."""
    return config_path(f"cpu/ablation_{sampler}.yaml")


def train_and_score(name: str, cfg_path: Path, data_root: Path, out: Path, train_airports: Sequence[str],
                    test_airports: Sequence[str], strategies: Sequence[str], minutes: float,
                    overrides: Optional[Dict] = None, resume: bool = False) -> Dict:
    """Train one model and score it on ``test_airports``.

    Training is skipped when ``<out>/<name>/best.pt`` exists, unless ``resume``: then it continues from
    ``last.pt`` up to ``train.max_epochs`` (a run already at the lr floor stays where it stopped).
    """
    run_dir = out / name
    ov = {"data.data_root": str(data_root), "data.airports": list(train_airports), "train.out_dir": str(run_dir),
          "train.max_minutes": float(minutes), **(overrides or {})}
    cfg = load_config(cfg_path, ov)
    if resume or not (run_dir / "best.pt").is_file():
        run_training(cfg, resume=resume)
    model, cfg = model_from_checkpoint(run_dir / "best.pt")
    res = evaluate_predictor(model, cfg, data_root, test_airports, strategies, "test")
    curve = [json.loads(x) for x in (run_dir / "log.jsonl").read_text().splitlines() if x.strip()]
    return {"name": name, "train_airports": list(train_airports), "results": res, "curve": curve}


def baselines(cfg: Config, data_root: Path, airports: Sequence[str], strategies: Sequence[str]) -> Dict:
    """Constant velocity and map following on the same test scenes (each scene built once for both)."""
    airfields = AmeliaSceneDataset(cfg, "test", data_root=data_root, airports=airports).airfields()
    predictors = {"constant_velocity": ConstantVelocity(cfg.scenes.fut_len),
                  "map_following": MapFollowing(airfields, cfg.model.num_modes, cfg.sampler, cfg.scenes.fut_len)}
    return evaluate_predictors(predictors, cfg, data_root, airports, strategies)


def run_overrides(max_scenes: Optional[int], epochs: Optional[int]) -> Dict:
    """Config overrides shared by every model of an experiment (scene cap, epoch cap)."""
    ov: Dict = {} if max_scenes is None else {"data.max_scenes_per_split": max_scenes}
    if epochs is not None:
        ov["train.max_epochs"] = int(epochs)
    return ov


def airport_config(name: str, data_root: Path, airport: str, max_scenes: Optional[int]) -> Config:
    """``configs/cpu/ablation_<name>.yaml`` on one airport's data (for scoring and statistics, not training)."""
    return load_config(ablation_config(name), {"data.data_root": str(data_root), "data.airports": [airport],
                                                                  **run_overrides(max_scenes, None)})


def run_ablation(data_root: Path, out: Path, minutes: float, airports: Sequence[str] = ABLATION_AIRPORTS,
                 samplers: Sequence[str] = SAMPLER_NAMES, max_scenes: Optional[int] = None,
                 epochs: Optional[int] = None, resume: bool = False, overrides: Optional[Dict] = None) -> Dict:
    """Same model, three context samplers, per airport; DESCENT-PRS vs baselines on random and critical agents.

    ``epochs`` gives every model the same epoch cap (``minutes`` then only caps a run); training stops
    earlier when the lr reaches ``train.min_lr``. Results merge into ``<out>/ablation.json``, so runs for
    different airports or samplers may go in parallel processes on one ``out``. ``overrides`` are further
    config keys for every model (e.g. ``{"train.seed": 1}``). Returns the merged file.
    """
    cap = {**run_overrides(max_scenes, epochs), **(overrides or {})}
    results: Dict = {}
    for icao in airports:
        for s in samplers:
            r = train_and_score(f"ablation_{s}_{icao.lower()}", ablation_config(s), data_root, out,
                                [icao], [icao], ("random", "critical"), minutes, cap, resume)
            results = merge_json(out / "ablation.json", {"ablation": {icao: {s: r}}}, depth=2)
        cfg = airport_config("prs", data_root, icao, max_scenes)
        results = merge_json(out / "ablation.json",
                             {"baselines": {icao: baselines(cfg, data_root, [icao], ("random", "critical"))}}, depth=1)
    return results


def run_multi(data_root: Path, out: Path, minutes: float, held_out: Sequence[str] = ("KMDW", "PANC"),
              airports: Sequence[str] = AIRPORTS, max_scenes: Optional[int] = None, epochs: Optional[int] = None,
              joint: bool = True, single: Sequence[str] = (), resume: bool = False,
              overrides: Optional[Dict] = None) -> Dict:
    """One joint model on all airports (unless ``joint`` is False), scored per airport; leave-one-airport-out
    for ``held_out``; and one model per airport in ``single``, trained on that airport's share of the joint
    model's scenes (same caps, same test scenes), for the joint-against-single comparison.
    Results merge into ``<out>/multi.json``; returns the merged file."""
    cfg_path = ablation_config("prs")
    ov = {"data.balanced": True, **run_overrides(max_scenes, epochs), **(overrides or {})}
    results: Dict = {}
    if joint:
        r = train_and_score("joint_all", cfg_path, data_root, out, airports, airports, ("random", "critical"), minutes, ov,
                            resume)
        results = merge_json(out / "multi.json", {"joint": r}, depth=0)
    for icao in held_out:
        rest = [a for a in airports if a != icao]
        # a left-out airport has no learned traffic flows: its models stay relative (model/route_flow.py)
        r = train_and_score(f"loo_{icao.lower()}", cfg_path, data_root, out, rest, [icao], ("random", "critical"), minutes,
                            {**ov, "model.route_flow": False}, resume)
        results = merge_json(out / "multi.json", {"loo": {icao: r}}, depth=1)
    for icao in single:
        r = train_and_score(f"single_{icao.lower()}", cfg_path, data_root, out, [icao], [icao], ("random", "critical"),
                            minutes, ov, resume)
        results = merge_json(out / "multi.json", {"single": {icao: r}}, depth=1)
    return results


def sampler_coverage(data_root: Path, airport: str, samplers: Sequence[str] = SAMPLER_NAMES, focal: str = "critical",
                     max_scenes: Optional[int] = None, every: int = 1, radius_m: float = 25.0,
                     steps: Sequence[int] = (20, 50)) -> Dict[str, Dict[str, float]]:
    """How much of where focal agents go each sampler's context covers, on the test split.

    For every ``every``-th test scene: the fraction of focal agents whose ground-truth position ``s``
    seconds ahead (each of ``steps``) lies within ``radius_m`` of a point of a context segment, and the
    mean number of context segments. Uses the ablation configs, so the contexts are the models' own.

    Returns:
        ``{sampler: {"scenes", "segments", "coverage@<s>"...}}``.
    """
    out: Dict[str, Dict[str, float]] = {}
    for name in samplers:
        ds = AmeliaSceneDataset(airport_config(name, data_root, airport, max_scenes), "test", focal=focal)
        items = ds.__getitems__(list(range(0, len(ds), every)))
        hits: Dict[int, List[bool]] = {t: [] for t in steps}
        segments = []
        for item in items:
            agent, seg = item[AGENT], item[SEGMENT]
            f = int(agent.focal.nonzero()[0])
            fut = to_world_t(agent.fut[f:f + 1, :, :2], agent.pos[f:f + 1], agent.yaw[f:f + 1])[0]  # [F, 2]
            pts = to_world_t(seg.points, seg.pos, seg.yaw).reshape(-1, 2)  # [S * P, 2]
            segments.append(seg.points.shape[0])
            for t in steps:
                if bool(agent.fut_mask[f, t - 1]) and len(pts):
                    hits[t].append(float(torch.cdist(fut[t - 1:t], pts).min()) <= radius_m)
        out[name] = {"scenes": len(items), "segments": sum(segments) / max(len(segments), 1),
                     **{f"coverage@{t}": sum(h) / max(len(h), 1) for t, h in hits.items()}}
    return out


def merge_json(path: Path, update: Dict, depth: int) -> Dict:
    """Merge ``update`` into the JSON object at ``path`` under an exclusive lock; returns the merged object.

    Dicts merge key by key for ``depth`` levels (``depth=1``: ``{"loo": {"KMDW": r}}`` replaces only
    ``loo.KMDW``); deeper values of ``update`` replace what was there.
    Parallel processes that write different keys of one file therefore lose nothing.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path.with_suffix(".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        current = json.loads(path.read_text()) if path.is_file() else {}
        merged = _merge(current, update, depth)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(merged, indent=1, sort_keys=True))
        tmp.replace(path)
    return merged


def _merge(old: Dict, new: Dict, depth: int) -> Dict:
    out = dict(old)
    for key, val in new.items():
        nested = depth > 0 and isinstance(val, dict) and isinstance(old.get(key), dict)
        out[key] = _merge(old[key], val, depth - 1) if nested else val
    return out


def _cell(res: Dict, airport: str, strategy: str, metric: str) -> str:
    v = res.get(airport, {}).get(strategy, {}).get(metric)
    return "–" if v is None or v != v else f"{v:.1f}"


def _pair(res: Dict, airport: str, first: tuple, second: tuple) -> str:
    """``"a / b"`` of two ``(strategy, metric)`` cells."""
    return f"{_cell(res, airport, *first)} / {_cell(res, airport, *second)}"


_FDE50_RANDOM_CRITICAL = (("random", "xy_2d/fde@50"), ("critical", "xy_2d/fde@50"))


def render_tables(ablation: Optional[Dict], multi: Optional[Dict]) -> str:
    """Markdown tables (paper layout, airports as columns) from ``ablation.json`` / ``multi.json``."""
    out: List[str] = []
    if ablation:
        out += ["Sampler ablation, mFDE@50 (m) on critical focal agents:", ""] + headline_rows(ablation) + [""]
        airports = list(ablation["ablation"])
        out += ["DESCENT (PRS) against the baselines, mFDE@20 / mFDE@50 (m):", "",
                "| predictor | focal | " + " | ".join(airports) + " |", "|---|---|" + "---|" * len(airports)]
        for name in ("DESCENT (PRS)", "constant_velocity", "map_following"):
            for strategy in ("random", "critical"):
                cells = []
                for a in airports:
                    res = (ablation["ablation"][a].get("prs", {}).get("results", {}) if name.startswith("DESCENT")
                           else ablation["baselines"].get(a, {}).get(name, {}))
                    cells.append(_pair(res, a, (strategy, "xy_2d/fde@20"), (strategy, "xy_2d/fde@50")))
                out.append(f"| {name} | {strategy} | " + " | ".join(cells) + " |")
        out.append("")
    if multi and "joint" in multi:
        joint = multi["joint"]["results"]
        airports = [a for a in joint if a != "all"]
        out += ["Joint model on all ten airports, mFDE@50 (m), random / critical focal agents:", "",
                "| | " + " | ".join(airports) + " |", "|---|" + "---|" * len(airports)]
        out.append("| joint | " + " | ".join(_pair(joint, a, *_FDE50_RANDOM_CRITICAL) for a in airports) + " |")
        if multi.get("single"):
            single, label = {a: r["results"] for a, r in multi["single"].items()}, "single-airport (same scenes)"
        else:
            single = {a: r["prs"]["results"] for a, r in (ablation or {}).get("ablation", {}).items() if "prs" in r}
            label = "single-airport (PRS ablation model)"
        out.append(f"| {label} | " + " | ".join(
            _pair(single[a], a, *_FDE50_RANDOM_CRITICAL) if a in single else "–" for a in airports) + " |")
        for a, r in multi.get("loo", {}).items():
            out.append(f"| leave-{a}-out (trained on the other nine) | " + " | ".join(
                _pair(r["results"], a, *_FDE50_RANDOM_CRITICAL) if b == a else "–" for b in airports) + " |")
        out.append("")
    if ablation or multi:
        out += ["How far each model trained:", ""] + training_rows(ablation, multi) + [""]
    return "\n".join(out)


def _runs(ablation: Optional[Dict], multi: Optional[Dict]) -> Dict[str, Dict[str, Dict]]:
    """Every trained run of the two result files, grouped for display: ``{group: {label: run}}``."""
    groups: Dict[str, Dict[str, Dict]] = {}
    for icao, by_sampler in (ablation or {}).get("ablation", {}).items():
        groups[f"ablation {icao}"] = {s: by_sampler[s] for s in SAMPLER_NAMES if s in by_sampler}
    if multi:
        multi_runs = ({"joint": multi["joint"]} if "joint" in multi else {})
        multi_runs.update({f"leave-{a}-out": r for a, r in multi.get("loo", {}).items()})
        if multi_runs:
            groups["multi-airport"] = multi_runs
        if multi.get("single"):
            groups["single-airport"] = dict(multi["single"])
    return groups


def training_rows(ablation: Optional[Dict], multi: Optional[Dict], tail: int = 5) -> List[str]:
    """Markdown rows: how far each model trained (epochs, final lr, best epoch, val-loss change at the end)."""
    rows = ["| run | epochs | final lr | best epoch (val loss) | val loss change over the last "
            f"{tail} epochs |", "|---|---|---|---|---|"]
    for group, runs in _runs(ablation, multi).items():
        for label, run in runs.items():
            curve = run["curve"]
            best = min(curve, key=lambda r: r["val/loss"])
            recent = curve[-(tail + 1):]
            change = (recent[-1]["val/loss"] - recent[0]["val/loss"]) / abs(recent[0]["val/loss"]) * 100
            rows.append(f"| {group}: {label} | {curve[-1]['epoch']} | {curve[-1]['lr']:.0e} | "
                        f"{best['epoch']} ({best['val/loss']:.2f}) | {change:+.1f} % |")
    return rows


def curves_png(ablation: Optional[Dict], multi: Optional[Dict], out: Path) -> Path:
    """Validation-loss curves of every run, one panel per ablation airport and one for the multi-airport runs."""
    from descent_pyg.viz.learning_curves import runs_curves_png

    panels = {g: {label: r["curve"] for label, r in runs.items()} for g, runs in _runs(ablation, multi).items()}
    return runs_curves_png(panels, out)


def headline_rows(results: Dict, metric: str = "xy_2d/fde@50", strategy: str = "critical") -> List[str]:
    """Markdown rows of the ablation table (paper layout: samplers as rows, airports as columns)."""
    airports = list(results["ablation"])
    rows = ["| sampler | " + " | ".join(airports) + " |", "|---|" + "---|" * len(airports)]
    for s in SAMPLER_NAMES:
        cells = [f"{results['ablation'][a][s]['results'][a][strategy][metric]:.1f}" if s in results["ablation"][a] else "–"
                 for a in airports]
        rows.append(f"| {s} | " + " | ".join(cells) + " |")
    return rows

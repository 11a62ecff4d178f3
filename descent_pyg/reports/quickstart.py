"""``descent quickstart``: the README's main job, end to end on simulated traffic.

simulate a few hours at one airport -> scene index -> train DESCENT for a bounded time -> evaluate it and
the two baselines on random and critical focal agents -> a report folder (markdown, JSON, PNGs).
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import numpy as np

from descent_pyg.baselines import ConstantVelocity, MapFollowing
from descent_pyg.core.config import Config, load_config
from descent_pyg.core.config_files import config_path
from descent_pyg.data.dataset import AmeliaSceneDataset
from descent_pyg.sim.simulate import simulate
from descent_pyg.training.checkpoints import load_checkpoint
from descent_pyg.training.evaluate import (
    Collected, evaluate_predictors, manoeuvre_table, markdown_table, model_from_checkpoint, turning_operation_table,
)
from descent_pyg.training.run import run_training

log = logging.getLogger(__name__)

STRATEGIES = ("random", "critical")
HEADLINE_METRIC = "xy_2d/fde@50"
OVERVIEW_SCENES = 12
QUICKSTART_CONFIG = "cpu/quickstart.yaml"  # the shipped config (core/config_files.py)


def learning_curve_png(log_path: Path, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [json.loads(line) for line in log_path.read_text().splitlines() if line.strip()]
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    ep = [r["epoch"] for r in rows]
    ax[0].plot(ep, [r["train/loss"] for r in rows], "o-", label="train")
    ax[0].plot(ep, [r["val/loss"] for r in rows], "o-", label="val")
    ax[0].set(xlabel="epoch", ylabel="loss (NLL + CE + SDF)", title="DESCENT loss (simulated traffic)")
    ax[1].plot(ep, [r["train/min_ade"] for r in rows], "o-", label="train")
    ax[1].plot(ep, [r["val/min_ade"] for r in rows], "o-", label="val")
    ax[1].set(xlabel="epoch", ylabel="best-mode ADE@50 (m)", title="winner-mode ADE")
    for a in ax:
        a.legend()
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def prs_example_png(cfg: Config, data_root: Path, out: Path) -> Path:
    """The context segments the configured sampler gives the first test scene's critical focal agent."""
    from descent_pyg.viz.subgraph import plot_scenes

    ds = AmeliaSceneDataset(cfg, "test", data_root=data_root, airports=cfg.data.airports[:1], focal="critical")
    item = ds[0]
    title = f"{cfg.sampler.name.upper()} context: {item['segment'].num_nodes} segments ({item.airport}, frame {item.frame})"
    return plot_scenes([(title, item)], ds.airfields()[cfg.data.airports[0]].segments, out)


def run_quickstart(out_dir: Path, airports: Sequence[str] = ("KMDW",), days: int = 6, hours: int = 2,
                   minutes: Optional[float] = None, seed: int = 0, config: Optional[Path] = None) -> Dict:
    """Run the whole pipeline; returns the summary dict also written to ``out_dir/report/results.json``."""
    t0 = time.monotonic()
    out_dir = Path(out_dir)
    data_root, report = out_dir / "data", out_dir / "report"
    report.mkdir(parents=True, exist_ok=True)
    sim = simulate(list(airports), hours=hours, days=days, start_date="2023-06-01", seed=seed, out_root=data_root)
    overrides = {"data.data_root": str(data_root), "data.airports": list(airports), "train.out_dir": str(out_dir / "run")}
    if minutes is not None:
        overrides["train.max_minutes"] = float(minutes)
    cfg = load_config(config or config_path(QUICKSTART_CONFIG), overrides)
    t_sim = time.monotonic() - t0
    record = run_training(cfg)
    t_train = time.monotonic() - t0 - t_sim

    model, cfg = model_from_checkpoint(Path(cfg.train.out_dir) / "best.pt")
    collect = Collected()
    airfields = AmeliaSceneDataset(cfg, "test", data_root=data_root, airports=airports).airfields()
    predictors = {"DESCENT": model, "constant velocity": ConstantVelocity(cfg.scenes.fut_len),
                  "map following": MapFollowing(airfields, cfg.model.num_modes, cfg.sampler, cfg.scenes.fut_len)}
    # one pass over the test scenes for all three (each scene built once)
    results = evaluate_predictors(predictors, cfg, data_root, airports, STRATEGIES, "test", {"DESCENT": collect})
    _write_report(report, results, record, collect, data_root, cfg, sim)
    summary = {
        "airports": list(airports), "simulated_files": sum(len(v) for v in sim.files.values()),
        "train_epochs": record.get("epoch"), "seconds": {"simulate": round(t_sim, 1), "train": round(t_train, 1),
                                                          "total": round(time.monotonic() - t0, 1)},
        "mFDE@50_m": {name: {s: res["all"][s][HEADLINE_METRIC] for s in STRATEGIES} for name, res in results.items()},
        "report": str(report),
    }
    (report / "results.json").write_text(json.dumps({"summary": summary, "results": results}, indent=2, sort_keys=True))
    return summary


def calibration_line(record: Optional[Dict]) -> str:
    """One report sentence on the checkpoint's confidence calibration (``training/calibration.py``)."""
    if not record:
        return "Mode probabilities: not calibrated (model.calibration_speeds_mps: null)."
    edges = record["speed_edges_mps"]
    bands = [f"< {edges[0]:g}"] + [f"{a:g}-{b:g}" for a, b in zip(edges, edges[1:])] + [f">= {edges[-1]:g}"]
    parts = [f"{band} m/s: T {t:.2f}, b {b:+.2f} ({n} scenes)"
             for band, t, b, n in zip(bands, record["temperature"], record["distance_bias"], record["scenes"])]
    return (f"Mode probabilities calibrated on the validation split ({'; '.join(parts)}): best-mode NLL "
            f"{record['nll_before']:.3f} -> {record['nll_after']:.3f} nats on those scenes.")


def turning_rows(collect: Collected, strategy: str = "critical", num: int = OVERVIEW_SCENES) -> List[int]:
    """Rows of ``collect`` for ``num`` turning scenes of ``strategy``, spread evenly over the test set."""
    rows = [i for i, (f, m) in enumerate(zip(collect.meta["focal"], collect.meta["manoeuvre"]))
            if f == strategy and m == "turning"]
    if len(rows) <= num:
        return rows
    return [rows[int(j)] for j in np.linspace(0, len(rows) - 1, num).round()]


def _write_report(report: Path, results: Dict, record: Dict, collect: Collected, data_root: Path, cfg: Config, sim) -> None:
    md = ["# descent quickstart report", "",
          "All figures are on **simulated** traffic (descent-pyg's simulator on the real Amelia-10 maps), not on the "
          "real Amelia-10 trajectories.", ""]
    for name, res in results.items():
        md.append(markdown_table(res, STRATEGIES, title=name))
        md.append(manoeuvre_table(res, STRATEGIES, title=f"{name} by manoeuvre (turning: ends > 50 m aside)"))
        md.append(turning_operation_table(res, STRATEGIES, title=f"{name}, turning scenes by operation"))
    md += ["", f"Training: {record.get('epoch')} epochs, last val loss {record.get('val/loss', float('nan')):.3f}."]
    md += [calibration_line(load_checkpoint(Path(cfg.train.out_dir) / "best.pt").get("calibration")), "",
           "![learning curve](learning_curve.png)", ""]
    learning_curve_png(Path(cfg.train.out_dir) / "log.jsonl", report / "learning_curve.png")
    try:
        from descent_pyg.maps.airfield import load_airfield
        from descent_pyg.maps.stats import render_airfield

        for icao in cfg.data.airports:
            render_airfield(load_airfield(icao, data_root=data_root, cfg=cfg.maps), report / f"map_{icao.lower()}.png")
            md.append(f"![{icao} map](map_{icao.lower()}.png)")
        prs_example_png(cfg, data_root, report / "prs_example.png")
        md.append("![PRS context of a critical test scene](prs_example.png)")
        from descent_pyg.viz.predictions import plot_overview, plot_predictions

        if plot_overview(collect, data_root, report / "turning_overview.png", turning_rows(collect)):
            md += ["", "Turning critical test scenes: do the modes take the branches?", "",
                   "![turning critical test scenes](turning_overview.png)", ""]
        for path in plot_predictions(collect, data_root, report / "predictions") or []:
            md.append(f"![prediction](predictions/{Path(path).name})")
    except ImportError as exc:  # pictures need the [viz] extra
        log.warning("pictures skipped: %s", exc)
    (report / "report.md").write_text("\n".join(md) + "\n")

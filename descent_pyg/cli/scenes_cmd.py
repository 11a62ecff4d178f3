"""``descent scenes``: index an airport's Amelia CSVs and report scene statistics."""

from __future__ import annotations

import argparse
import json
import logging
import time
from pathlib import Path

import numpy as np

from descent_pyg.core.airports import normalize_icao
from descent_pyg.core.config import SceneConfig
from descent_pyg.data.criticality import scoring_hold_lines_km

log = logging.getLogger(__name__)
PERCENTILES = (1, 5, 10, 25, 50, 75, 90, 95, 99)


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("scenes", help="build the Amelia scene index of an airport and report statistics")
    p.add_argument("--data-root", type=Path, required=True, help="Amelia-layout data root (raw_trajectories/<icao>/*.csv)")
    p.add_argument("--airport", required=True, help="ICAO code")
    p.add_argument("--skip", type=int, default=1, help="window stride (Amelia default 1)")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument("--export-amelia", type=Path, default=None, metavar="OUT", help="write Amelia scene pickles")
    p.add_argument("--write-splits", action="store_true", help="write day and random split lists to the data root")
    p.add_argument("--amelia-compat", action="store_true",
                   help="reproduce AmeliaScenes' row shift of agents with absent frames (scenes.amelia_compat)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from descent_pyg.data.scene_index import build_airport_index
    from descent_pyg.data.splits import SPLIT_TYPES, make_splits, write_splits

    t0 = time.perf_counter()
    icao = normalize_icao(args.airport)
    cfg = SceneConfig(skip=args.skip, amelia_compat=args.amelia_compat)
    index = build_airport_index(args.data_root, icao, cfg, scoring_hold_lines_km(Path(args.data_root), icao))
    n_agents = index.num_agents
    stems = [p.stem for fi, p in enumerate(index.paths) if np.any(index.scene_file == fi)]
    splits = {}
    for split_type in SPLIT_TYPES:
        parts = make_splits(icao, stems, split_type)
        splits[split_type] = {k: len(v) for k, v in parts.items()}
        if args.write_splits:
            write_splits(args.data_root, icao, parts, split_type)
    crit = index.scene_scores[:, 3]
    report = {
        "airport": icao, "files": len(index.paths), "files_with_scenes": len(stems), "scenes": len(index),
        "agents_per_scene": _stats(n_agents), "valid_agents_per_scene": _stats(np.add.reduceat(
            index.agent_valid.astype(int), index.ptr[:-1]) if len(index) else np.zeros(0)),
        "splits": splits,
        "critical_percentiles": {str(q): float(v) for q, v in zip(PERCENTILES, np.percentile(crit, PERCENTILES))}
        if len(index) else {},
        "rejected_windows": index.stats.get("reject", {}), "dropped_rows": index.stats.get("dropped", {}),
    }
    if args.export_amelia is not None:
        from descent_pyg.data.export_amelia import export_amelia
        report["export"] = export_amelia(index, args.export_amelia)
    report["seconds"] = round(time.perf_counter() - t0, 3)
    print(json.dumps(report, indent=2) if args.json else _text(report))
    return 0


def _stats(x: np.ndarray) -> dict:
    if len(x) == 0:
        return {"mean": 0.0, "min": 0, "max": 0}
    return {"mean": float(np.mean(x)), "min": int(np.min(x)), "max": int(np.max(x))}


def _text(report: dict) -> str:
    return "\n".join(f"{k}: {v}" for k, v in report.items())

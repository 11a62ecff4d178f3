"""``descent quickstart``: simulate -> scenes -> train (bounded) -> evaluate vs baselines -> report folder."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from descent_pyg.core.airports import parse_airports


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("quickstart", help="the main job end to end on simulated traffic (about 15 min on 2 CPU cores)")
    p.add_argument("--out", default="out/quickstart", help="output folder (data root, run, report)")
    p.add_argument("--airport", nargs="+", default=["KMDW"], help="ICAO codes to simulate and train on (default KMDW)")
    p.add_argument("--days", type=int, default=6, help="simulated days (the day split needs >= 4)")
    p.add_argument("--hours", type=int, default=2, help="simulated hours per day")
    p.add_argument("--minutes", type=float, default=None, help="training time budget (default: the config's)")
    p.add_argument("--config", default=None, help="training YAML (default: the shipped configs/cpu/quickstart.yaml)")
    p.add_argument("--seed", type=int, default=0, help="seed of the simulated traffic")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from descent_pyg.reports.quickstart import run_quickstart

    summary = run_quickstart(Path(args.out), parse_airports(args.airport), args.days, args.hours, args.minutes,
                             args.seed, Path(args.config) if args.config else None)
    print(json.dumps(summary, indent=2, sort_keys=True))
    return 0

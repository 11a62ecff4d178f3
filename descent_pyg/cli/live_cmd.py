"""``descent live``: predict every agent each second on a surveillance feed, with separation / incursion alerts.

Examples::

    descent live --checkpoint run/best.pt --airport KMDW --input feed.csv --out preds.jsonl --alerts alerts.jsonl
    tail -f adsb.jsonl | descent live --checkpoint run/best.pt --airport KMDW --input - --alerts alerts.jsonl
    descent live --checkpoint run/best.pt --airport KMDW --input - --format opensky --pace fast < recorded.jsonl

Input conventions, timing and the output lines: docs/live.md.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

from descent_pyg.core.errors import DescentInputError

log = logging.getLogger(__name__)


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--checkpoint", required=True, help="checkpoint written by descent train (e.g. RUN/best.pt)")
    p.add_argument("--airport", required=True, help="ICAO code of the feed's airport")
    p.add_argument("--data-root", default=None, help="Amelia root whose map and limits.json to use (as in training)")
    p.add_argument("--silence-s", type=float, default=None,
                   help="drop an agent after this many seconds without a report (default 15)")
    p.add_argument("--stale-s", type=float, default=None,
                   help="flag an agent stale (and leave it out of the alerts) after this many seconds without a "
                        "report (default 11)")
    p.add_argument("--lag-s", type=float, default=None,
                   help="allowed lateness: a second closes once the feed's clock is this far past its end (default 1.5)")
    p.add_argument("--max-skew-s", type=float, default=None,
                   help="reject a report whose time is farther than this from the feed's clock (default 30)")
    p.add_argument("--min-probability", type=float, default=None, help="alert threshold on the joint probability")
    p.add_argument("--confirm-ticks", type=int, default=None,
                   help="an alert opens once its conflict is predicted at this many consecutive ticks "
                        "(the state logic's open at their first: StateLogicConfig.confirm_ticks)")
    p.add_argument("--context-agents", type=int, default=None,
                   help="most agents in each agent's scene, the nearest (default 16; 0: every agent)")
    p.add_argument("--threads", type=int, default=1, help="torch intra-op threads (default 1: shared 2-core machines)")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("live", help="predict every agent each second on a live feed; separation / runway-incursion alerts")
    _common(p)
    p.add_argument("--input", required=True, help="feed: a file, a growing file with --follow, or - for stdin")
    p.add_argument("--format", default="auto", choices=("auto", "csv", "traffic", "opensky", "readsb", "adsb"),
                   help="input convention (docs/live.md): Amelia csv, JSON lines of traffic (ft, kt), opensky state "
                        "vectors (m, m/s) or readsb aircraft.json entries; auto: from the first line; adsb: traffic")
    p.add_argument("--csv-start", type=float, default=None,
                   help="unix time of a CSV's Frame 0 (default: from an Amelia file name; needed on stdin)")
    p.add_argument("--follow", action="store_true", help="keep reading the file as it grows (like tail -f)")
    p.add_argument("--pace", default=None, choices=("fast", "realtime"),
                   help="fast: replay as fast as it runs, every second predicted; realtime: the clock is the wall "
                        "clock, a late tick skips to the newest second (default: realtime for --follow and stdin)")
    p.add_argument("--predictor", default="descent", choices=("descent", "constant_velocity"),
                   help="what predicts: the checkpoint's network, or the constant-velocity baseline on the same scenes")
    p.add_argument("--out", default="-", help="predictions, JSON lines (default stdout)")
    p.add_argument("--alerts", default=None, help="alerts, JSON lines")
    p.add_argument("--incursion-alerts", default="confirmed", choices=("confirmed", "state-logic", "predictor"),
                   help="runway-incursion alerts from the state-based safety logic with its cautions made warnings "
                        "where the predicted modes confirm them (default: within 1 false warning per hour and earlier "
                        "than the state logic alone, docs/alerts.md), from the state logic alone, or from the "
                        "predicted modes; separation alerts come from the modes")
    p.add_argument("--realtime", action="store_true", help="the same as --pace realtime")
    p.add_argument("--serve", default=None, metavar="HOST:PORT",
                   help="serve the live display page on this address (PORT alone: 127.0.0.1; off by default)")
    p.set_defaults(func=run_live)


def live_config(args: argparse.Namespace) -> "object":
    from dataclasses import replace

    from descent_pyg.live.config import LiveConfig

    cfg = LiveConfig()
    for name in ("silence_s", "stale_s", "max_skew_s"):
        value = getattr(args, name, None)
        if value is not None:
            if not value > 0:
                raise DescentInputError(f"--{name.replace('_', '-')} must be > 0", field=f"--{name.replace('_', '-')}")
            cfg = replace(cfg, **{name: value})
    if getattr(args, "lag_s", None) is not None:
        if not args.lag_s >= 0:
            raise DescentInputError("--lag-s must be >= 0", field="--lag-s")
        cfg = replace(cfg, lag_s=args.lag_s)
    if args.min_probability is not None:
        if not 0.0 < args.min_probability <= 1.0:
            raise DescentInputError("--min-probability must be in (0, 1]", field="--min-probability")
        cfg = replace(cfg, min_probability=args.min_probability)
    if getattr(args, "confirm_ticks", None) is not None:
        if args.confirm_ticks < 1:
            raise DescentInputError("--confirm-ticks must be >= 1", field="--confirm-ticks")
        cfg = replace(cfg, confirm_ticks=args.confirm_ticks)
    if args.context_agents is not None:
        if args.context_agents < 0:
            raise DescentInputError("--context-agents must be >= 0 (0: every agent)", field="--context-agents")
        cfg = replace(cfg, context_agents=args.context_agents)
    return cfg


def run_live(args: argparse.Namespace) -> int:
    from descent_pyg.live.session import run_session

    if args.follow and args.input == "-":
        raise DescentInputError("--follow needs a file, not stdin", field="--follow")
    pace = args.pace or ("realtime" if args.realtime or args.follow or args.input == "-" else "fast")
    if args.realtime and args.pace == "fast":
        raise DescentInputError("--realtime contradicts --pace fast", field="--pace")
    summary = run_session(Path(args.checkpoint), args.airport, args.input, args.out, args.alerts, fmt=args.format,
                          follow=args.follow, realtime=pace == "realtime",
                          data_root=Path(args.data_root) if args.data_root else None, live=live_config(args),
                          threads=args.threads, csv_start=args.csv_start, predictor=args.predictor,
                          serve=args.serve, incursion_alerts=args.incursion_alerts)
    print(json.dumps(summary, sort_keys=True), file=sys.stderr)
    return 0

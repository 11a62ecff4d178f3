"""``descent live``: predict every agent each second on a surveillance feed, with separation / incursion alerts.

Examples::

    descent live --checkpoint run/best.pt --airport KMDW --input feed.csv --out preds.jsonl --alerts alerts.jsonl
    tail -f adsb.jsonl | descent live --checkpoint run/best.pt --airport KMDW --input - --alerts alerts.jsonl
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
    p.add_argument("--checkpoint", required=True)
    p.add_argument("--airport", required=True)
    p.add_argument("--data-root", default=None, help="Amelia root whose map and limits.json to use (as in training)")
    p.add_argument("--silence-s", type=float, default=None, help="drop an agent after this many seconds without a report")
    p.add_argument("--min-probability", type=float, default=None, help="alert threshold on the joint probability")
    p.add_argument("--confirm-ticks", type=int, default=None,
                   help="an alert opens once its conflict is predicted at this many consecutive ticks")
    p.add_argument("--context-agents", type=int, default=None,
                   help="most agents in each agent's scene, the nearest (default 16; 0: every agent)")
    p.add_argument("--threads", type=int, default=1, help="torch intra-op threads (default 1: shared 2-core machines)")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("live", help="predict every agent each second on a live feed; separation / runway-incursion alerts")
    _common(p)
    p.add_argument("--input", required=True, help="feed: a file, a growing file with --follow, or - for stdin")
    p.add_argument("--format", default="auto", choices=("auto", "csv", "adsb"))
    p.add_argument("--follow", action="store_true", help="keep reading the file as it grows (like tail -f)")
    p.add_argument("--out", default="-", help="predictions, JSON lines (default stdout)")
    p.add_argument("--alerts", default=None, help="alerts, JSON lines")
    p.add_argument("--realtime", action="store_true", help="skip to the newest second when a tick runs late "
                   "(default for --follow and stdin)")
    p.add_argument("--serve", default=None, metavar="HOST:PORT",
                   help="serve the live display page on this address (PORT alone: 127.0.0.1; off by default)")
    p.set_defaults(func=run_live)


def live_config(args: argparse.Namespace) -> "object":
    from dataclasses import replace

    from descent_pyg.live.config import LiveConfig

    cfg = LiveConfig()
    if args.silence_s is not None:
        if args.silence_s <= 0:
            raise DescentInputError("--silence-s must be > 0", field="--silence-s")
        cfg = replace(cfg, silence_s=args.silence_s)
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
    summary = run_session(Path(args.checkpoint), args.airport, args.input, args.out, args.alerts, fmt=args.format,
                          follow=args.follow, realtime=args.realtime or args.follow or args.input == "-",
                          data_root=Path(args.data_root) if args.data_root else None, live=live_config(args),
                          threads=args.threads, serve=args.serve)
    print(json.dumps(summary, sort_keys=True), file=sys.stderr)
    return 0

"""``descent simulate``: write a simulated Amelia-10 data root (see :mod:`descent_pyg.sim.simulate`).

Example::

    descent simulate --airport KBOS --airport KSFO --hours 2 --days 1 --start 2023-01-01 --seed 0 --out data/sim
    descent simulate --airport all --hours 1 --out data/sim --calibrate

Prints one JSON object: files written per airport, event counts, seconds per simulated hour and,
with ``--calibrate``, the calibration statistics (and one PNG per airport, ``sim_<icao>.png``, under
``--png-dir``, default ``ROOT/calibration``).
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import statistics
from pathlib import Path

from descent_pyg.core.airports import parse_airports
from descent_pyg.core.errors import DescentInputError


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``simulate`` subcommand."""
    p = subparsers.add_parser("simulate", help="simulate surface traffic and write an Amelia-layout data root")
    p.add_argument("--airport", action="append", required=True, help="ICAO code (repeatable, comma lists) or 'all'")
    p.add_argument("--hours", type=int, default=1, help="consecutive hours per day (1-24)")
    p.add_argument("--days", type=int, default=1, help="number of days")
    p.add_argument("--start", default="2023-01-01", help="first day, YYYY-MM-DD (UTC)")
    p.add_argument("--start-hour", type=int, default=12, help="first UTC hour of each day (default 12)")
    p.add_argument("--seed", type=int, default=0, help="random seed of the traffic (same seed, same files)")
    p.add_argument("--out", required=True, help="data root to write")
    p.add_argument("--no-graph", action="store_true", help="do not write semantic_graph.pkl")
    p.add_argument("--calibrate", action="store_true", help="also compute calibration statistics and PNGs")
    p.add_argument("--png-dir", default=None, help="where --calibrate writes sim_<icao>.png (default ROOT/calibration)")
    p.add_argument("--inject-errors", type=float, default=None, metavar="P",
                   help="inject operational errors, each with probability P: a runway crossing taxiing towards its "
                        "hold line while the runway is owned misses the hold-short and drives on (cause missed_hold); "
                        "one held at its line proceeds onto the occupied runway (cause held_then_entered); each "
                        "departure / arrival closes on the one ahead. True events go to "
                        "ROOT/injected_events/<icao>.jsonl (see descent_pyg.sim.errors)")
    p.add_argument("--keep-separation", action="store_true",
                   help="traffic that keeps its separation: stands beside their taxiway nodes (through traffic "
                        "passes parked aircraft farther than 45 m) and queues that wait behind their head instead of "
                        "breaking out after 30 s (car-following is broken only in a deadlock). Off by default, so the "
                        "roots behind the published figures are written again unchanged (descent_pyg.sim.params)")
    p.set_defaults(func=run)


def _check(args: argparse.Namespace) -> None:
    if not 1 <= args.hours <= 24:
        raise DescentInputError(f"--hours must be in 1..24, got {args.hours}", field="--hours")
    if args.days < 1:
        raise DescentInputError(f"--days must be >= 1, got {args.days}", field="--days")
    if args.inject_errors is not None and not 0.0 <= args.inject_errors <= 1.0:
        raise DescentInputError(f"--inject-errors must be in [0, 1], got {args.inject_errors}", field="--inject-errors")
    if not 0 <= args.start_hour <= 23 or args.start_hour + args.hours > 24:
        raise DescentInputError("--start-hour + --hours must stay within one UTC day", field="--start-hour")
    try:
        dt.datetime.strptime(args.start, "%Y-%m-%d")
    except ValueError:
        raise DescentInputError(f"--start must be YYYY-MM-DD, got {args.start!r}", field="--start") from None


def run(args: argparse.Namespace) -> int:
    """Run the simulation and print a JSON summary."""
    _check(args)
    from descent_pyg.sim.simulate import simulate

    from descent_pyg.sim.errors import ErrorParams
    from descent_pyg.sim.params import KEEP_SEPARATION, SimParams

    airports = parse_airports(args.airport)
    rate = args.inject_errors
    errors = None if rate is None else ErrorParams(rate, rate, missed_hold_p=rate)  # all kinds at the one rate
    report = simulate(airports, args.hours, args.days, args.start, args.seed, Path(args.out), start_hour=args.start_hour,
                      keep_truth=args.calibrate, write_graph=not args.no_graph, errors=errors,
                      params=KEEP_SEPARATION if args.keep_separation else SimParams())
    out = {
        "files": {k: [str(p) for p in v] for k, v in report.files.items()},
        "counts": report.counts,
        "seconds_per_hour_median": statistics.median(report.seconds_per_hour),
    }
    if args.calibrate:
        from descent_pyg.sim.calibration import calibrate

        out["calibration"] = calibrate(report, Path(args.png_dir) if args.png_dir else Path(args.out) / "calibration")
    print(json.dumps(out, indent=2, sort_keys=True))
    return 0

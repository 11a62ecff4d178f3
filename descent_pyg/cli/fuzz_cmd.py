"""``descent fuzz``: mutation-fuzz every reader (see :mod:`descent_pyg.reliability.fuzz`).

Example::

    descent fuzz --cases 20000 --seed 1 --out fuzz_report.json

Prints a JSON summary (cases, seconds, failures, outcome counts per kind); ``--out`` also writes the full
report with every failure (mutator, exception, traceback tail). Exit code 1 when any case failed.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

from descent_pyg.core.errors import DescentInputError


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``fuzz`` subcommand."""
    p = subparsers.add_parser("fuzz", help="mutation-fuzz the readers of every input file")
    p.add_argument("--cases", type=int, default=2000, help="number of cases")
    p.add_argument("--seed", type=int, default=0, help="master seed (case i is reproducible from (seed, i))")
    p.add_argument("--out", default=None, help="write the full JSON report here")
    p.add_argument("--work", default=None, help="scratch folder (default: a temporary folder)")
    p.add_argument("--case-timeout", type=float, default=5.0, metavar="S",
                   help="seconds one case may take before it counts as a failure (a hang); default 5")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from descent_pyg.reliability.fuzz import fuzz
    from descent_pyg.reliability.seeds import make_seed_files

    if args.cases < 1 or not args.case_timeout > 0:
        raise DescentInputError(f"need --cases >= 1 and --case-timeout > 0, got {args.cases} and {args.case_timeout}",
                                field="--cases" if args.cases < 1 else "--case-timeout")
    with tempfile.TemporaryDirectory(prefix="descent_fuzz_") as tmp:
        work = Path(args.work or tmp)
        seeds = make_seed_files(work / "seed_data", seed=args.seed)
        report = fuzz(seeds, work / "cases", args.cases, seed=args.seed, case_timeout_s=args.case_timeout).to_dict()
    if args.out:
        Path(args.out).write_text(json.dumps(report, indent=2, sort_keys=True))
    summary = {k: report[k] for k in ("cases", "seconds", "failures", "outcomes")}
    print(json.dumps(summary, indent=2, sort_keys=True))
    return 1 if report["failures"] else 0

"""Entry point of the ``descent`` command.

Each subcommand lives in its own module exposing ``register(subparsers)``, which adds a parser whose
``func`` default takes the parsed namespace and returns an exit code. Expected bad input
(:class:`~descent_pyg.core.errors.DescentInputError`) is printed as one line, exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from typing import List, Optional

from descent_pyg.core.errors import DescentInputError

# Subcommand modules, in help order.
COMMANDS = (
    "descent_pyg.cli.maps_cmd",
    "descent_pyg.cli.scenes_cmd",
    "descent_pyg.cli.simulate_cmd",
    "descent_pyg.cli.train_cmd",
    "descent_pyg.cli.evaluate_cmd",
    "descent_pyg.cli.calibrate_cmd",
    "descent_pyg.cli.fuzz_cmd",
    "descent_pyg.cli.inspect_cmd",
    "descent_pyg.cli.quickstart_cmd",
    "descent_pyg.cli.bench_cmd",
    "descent_pyg.cli.experiments_cmd",
    "descent_pyg.cli.live_cmd",
    "descent_pyg.cli.alerts_cmd",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="descent", description="DESCENT airport surface movement prediction")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = parser.add_subparsers(dest="command", required=True)
    for name in COMMANDS:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: Optional[List[str]] = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    try:
        return int(args.func(args) or 0)
    except DescentInputError as exc:
        print(f"descent {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

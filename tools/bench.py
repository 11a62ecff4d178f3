"""Thin wrapper: `python tools/bench.py ARGS` == `descent bench ARGS`."""

import sys

from descent_pyg.cli.main import main

if __name__ == "__main__":
    sys.exit(main(["bench", *sys.argv[1:]]))

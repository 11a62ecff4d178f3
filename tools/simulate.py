"""Thin wrapper: `python tools/simulate.py ARGS` == `descent simulate ARGS`."""

import sys

from descent_pyg.cli.main import main

if __name__ == "__main__":
    sys.exit(main(["simulate", *sys.argv[1:]]))

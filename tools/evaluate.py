"""Thin wrapper: `python tools/evaluate.py ARGS` == `descent evaluate ARGS`."""

import sys

from descent_pyg.cli.main import main

if __name__ == "__main__":
    sys.exit(main(["evaluate", *sys.argv[1:]]))

"""Thin wrapper: `python tools/inspect_subgraph.py ARGS` == `descent inspect ARGS`."""

import sys

from descent_pyg.cli.main import main

if __name__ == "__main__":
    sys.exit(main(["inspect", *sys.argv[1:]]))

"""Thin wrapper: `python tools/maps.py ARGS` == `descent maps ARGS`."""

import sys

from descent_pyg.cli.main import main

if __name__ == "__main__":
    sys.exit(main(["maps", *sys.argv[1:]]))

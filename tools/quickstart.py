"""Thin wrapper: `python tools/quickstart.py ARGS` == `descent quickstart ARGS`."""

import sys

from descent_pyg.cli.main import main

if __name__ == "__main__":
    sys.exit(main(["quickstart", *sys.argv[1:]]))

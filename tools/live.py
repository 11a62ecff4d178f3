"""Thin wrapper: ``python tools/live.py ...`` = ``descent live ...``."""

import sys

from descent_pyg.cli.main import main

if __name__ == "__main__":
    sys.exit(main(["live"] + sys.argv[1:]))

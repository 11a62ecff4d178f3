"""Thin wrapper: ``python tools/alerts_eval.py ...`` = ``descent alerts-eval ...``."""

import sys

from descent_pyg.cli.main import main

if __name__ == "__main__":
    sys.exit(main(["alerts-eval"] + sys.argv[1:]))

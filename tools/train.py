"""Thin wrapper: `python tools/train.py ARGS` == `descent train ARGS`."""

import sys

from descent_pyg.cli.main import main

if __name__ == "__main__":
    sys.exit(main(["train", *sys.argv[1:]]))

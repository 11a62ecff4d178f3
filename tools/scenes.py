"""Thin wrapper: `python tools/scenes.py ARGS` == `descent scenes ARGS`."""

import sys

from descent_pyg.cli.main import main

if __name__ == "__main__":
    sys.exit(main(["scenes", *sys.argv[1:]]))

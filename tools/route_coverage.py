"""``python tools/route_coverage.py --config C --data-root R [--set routes.KEY=V ...]``: candidate-route coverage.

Prints :func:`descent_pyg.reports.route_coverage.route_coverage` as a markdown table (``--json`` for JSON): the
share of focal agents whose ground truth stays within ``--tol-m`` of some candidate route, per manoeuvre class
and, for turning scenes, per current segment type. Needs no model: it measures the route enumeration itself.
"""

import argparse
import json
from pathlib import Path

from descent_pyg.cli.train_cmd import parse_overrides
from descent_pyg.core.config import load_config
from descent_pyg.reports.route_coverage import coverage_markdown, route_coverage


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", type=Path, required=True)
    ap.add_argument("--data-root", type=Path, required=True)
    ap.add_argument("--split", default="val", choices=("train", "val", "test"))
    ap.add_argument("--focal", default="critical")
    ap.add_argument("--tol-m", type=float, default=25.0)
    ap.add_argument("--max-scenes", type=int, default=None)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a config key")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    cfg = load_config(args.config, overrides=parse_overrides(args.set))
    result = route_coverage(cfg, args.data_root, args.split, args.focal, args.tol_m, args.max_scenes)
    print(json.dumps(result, indent=2) if args.json else coverage_markdown(result))


if __name__ == "__main__":
    main()

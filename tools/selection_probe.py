"""``python tools/selection_probe.py --checkpoint C --data-root R``: candidates against the k chosen modes.

Prints :func:`descent_pyg.reports.selection.selection_probe` as a markdown table (``--json`` for JSON): per
manoeuvre class, minFDE and lateral hit over all route candidates, the k most confident, suppression and
coverage selection.
"""

import argparse
import json
from pathlib import Path

from descent_pyg.reports.selection import selection_markdown, selection_probe


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", type=Path, required=True)
    ap.add_argument("--data-root", type=Path, required=True)
    ap.add_argument("--max-scenes", type=int, default=3000)
    ap.add_argument("--focal", default="critical")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    result = selection_probe(args.checkpoint, args.data_root, args.max_scenes, args.focal)
    print(json.dumps(result, indent=2) if args.json else selection_markdown(result))


if __name__ == "__main__":
    main()

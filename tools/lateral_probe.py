"""``python tools/lateral_probe.py --checkpoint C --data-root R``: what of a turn reaches the motion tokens.

Prints the figures of :func:`descent_pyg.reports.probes.lateral_probe` as JSON.
"""

import argparse
import json
from pathlib import Path

from descent_pyg.reports.probes import lateral_probe


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", type=Path, required=True)
    ap.add_argument("--data-root", type=Path, required=True)
    ap.add_argument("--max-scenes", type=int, default=1500)
    ap.add_argument("--focal", default="critical")
    args = ap.parse_args()
    print(json.dumps(lateral_probe(args.checkpoint, args.data_root, args.max_scenes, args.focal), indent=2))


if __name__ == "__main__":
    main()

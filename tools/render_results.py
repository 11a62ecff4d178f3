"""Fill the generated tables of README.md and RESULTS.md from docs/results/*.json.

    python tools/render_results.py            # rewrite the blocks
    python tools/render_results.py --check    # exit 1 when a committed block differs from the generator
"""

import argparse
import logging
import sys
from pathlib import Path

from descent_pyg.core.errors import DescentInputError
from descent_pyg.reports.results_doc import render_files

REPO = Path(__file__).resolve().parents[1]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("files", nargs="*", default=[str(REPO / "README.md"), str(REPO / "RESULTS.md")],
                        help="markdown files with generated blocks (default README.md RESULTS.md)")
    parser.add_argument("--results-dir", default=str(REPO / "docs" / "results"), help="folder of the JSON files")
    parser.add_argument("--check", action="store_true", help="compare only; exit 1 when a block is stale")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    try:
        stale, messages = render_files(args.files, Path(args.results_dir), write=not args.check)
    except DescentInputError as exc:
        print(f"render_results: error: {exc}", file=sys.stderr)
        return 2
    for message in messages:
        logging.info(message)
    for path in stale:
        logging.info("%s: %s", path, "generated blocks differ from the generator" if args.check else "updated")
    return 1 if args.check and stale else 0


if __name__ == "__main__":
    sys.exit(main())

"""Feed-variant table: ``python tools/feed_variants.py --root ROOT --checkpoint CKPT [--seconds 300] [--out-dir DIR]``.

Builds the variants of :mod:`descent_pyg.live.feed_variants` from the root's first KMDW CSV, runs each through
``descent live`` and prints the markdown table of :mod:`descent_pyg.live.variant_report` (and writes it as JSON).
"""

import argparse
import json
import logging
from pathlib import Path

from descent_pyg.data.amelia_csv import list_track_files
from descent_pyg.live.feed_variants import read_truth
from descent_pyg.live.variant_report import markdown, variant_table


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--root", required=True, help="simulated Amelia root")
    p.add_argument("--checkpoint", required=True, help="descent train checkpoint")
    p.add_argument("--airport", default="KMDW", help="airport of the root")
    p.add_argument("--seconds", type=int, default=300, help="seconds of the first CSV to use")
    p.add_argument("--seed", type=int, default=0, help="seed of the variants' random draws")
    p.add_argument("--predictor", default="descent", choices=("descent", "constant_velocity"), help="descent live --predictor")
    p.add_argument("--out-dir", default="feed_variants", help="where the feeds, outputs and table go")
    args = p.parse_args()
    logging.basicConfig(level=logging.INFO)
    truth = read_truth(list_track_files(Path(args.root), args.airport)[0], args.seconds)
    out = Path(args.out_dir)
    rows = variant_table(truth, out, Path(args.checkpoint), args.airport, args.seed,
                         extra=["--data-root", args.root, "--predictor", args.predictor])
    (out / f"table_{args.predictor}.json").write_text(json.dumps(rows, indent=1, default=str))
    print(markdown(rows))


if __name__ == "__main__":
    main()

"""``python tools/branch_misses.py --predictions P [--checkpoint CK | --config C] [--data-root R]``: why modes miss the branch.

Reads a prediction file of ``descent evaluate --export-predictions`` and prints
:func:`descent_pyg.reports.branch_misses.branch_misses` as a markdown table (``--json`` for JSON): per operation, the
branch hit rate and the share of the junction scenes missed because the modes took a twin of the ground truth's
branch (one that meets it again within ``--rejoin-m``), stopped short of the junction or went elsewhere, or took
another branch; and how many ground truths end behind the agent with no mode there. The checkpoint (or config) gives
the map and association settings the evaluation used; without either, the defaults.
"""

import argparse
import json
from pathlib import Path

from descent_pyg.core.config import Config, load_config
from descent_pyg.core.errors import DescentInputError
from descent_pyg.maps.airfield import load_airfield
from descent_pyg.reports.branch_misses import REJOIN_M, branch_misses, load_predictions, misses_markdown
from descent_pyg.training.checkpoints import load_checkpoint
from descent_pyg.training.evaluate import checkpoint_config

REQUIRED = ("loc", "gt", "mask", "focal_pos", "focal_yaw", "airport", "operation")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--predictions", type=Path, required=True)
    src = ap.add_mutually_exclusive_group()
    src.add_argument("--checkpoint", type=Path, default=None)
    src.add_argument("--config", type=Path, default=None)
    ap.add_argument("--data-root", type=Path, default=None, help="where the maps are (default: the shipped ones)")
    ap.add_argument("--rejoin-m", type=float, default=REJOIN_M)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    if args.checkpoint is not None:
        cfg = checkpoint_config(load_checkpoint(args.checkpoint)["config"], source=str(args.checkpoint))
    else:
        cfg = load_config(args.config) if args.config is not None else Config()
    pred = load_predictions(args.predictions)
    for key in REQUIRED:
        if key not in pred:
            raise DescentInputError("missing array (written by descent evaluate --export-predictions)",
                                    file=args.predictions, field=key)
    airfields = {icao: load_airfield(icao, data_root=args.data_root, cfg=cfg.maps) for icao in sorted(set(pred["airport"]))}
    result = branch_misses(pred, airfields, cfg.sampler, args.rejoin_m)
    print(json.dumps(result, indent=2) if args.json else misses_markdown(result))


if __name__ == "__main__":
    main()

"""``descent evaluate --checkpoint C --data-root R --airport A|all --focal random critical --split test``.

Prints the headline table, the breakdown by manoeuvre, the turning scenes by operation and the scenes by track file
(``--json``: the nested results of :func:`descent_pyg.training.evaluate.evaluate_predictor`, with ``by_manoeuvre``,
``by_operation``, ``turning_by_operation`` and ``by_file`` under every strategy)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from descent_pyg.core.airports import parse_airports
from descent_pyg.core.errors import DescentInputError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("evaluate", help="score a checkpoint under the Amelia protocol")
    p.add_argument("--checkpoint", required=True, help="checkpoint written by descent train (e.g. RUN/best.pt)")
    p.add_argument("--data-root", required=True, help="Amelia-layout data root to score on")
    p.add_argument("--airport", nargs="+", default=None, help="ICAO codes or 'all' (default: the training airports)")
    p.add_argument("--focal", nargs="+", default=["random", "critical"], help="random, critical, amelia_top5")
    p.add_argument("--split", default="test", choices=("train", "val", "test"), help="which split to score (default test)")
    p.add_argument("--json", action="store_true", help="print JSON instead of the markdown table")
    p.add_argument("--export-predictions", default=None, metavar="F.npz", help="write every prediction (documented arrays)")
    p.add_argument("--plots", default=None, metavar="DIR", help="write PNGs of sample predictions")
    p.add_argument("--batch-size", type=int, default=64, help="scenes per forward pass")
    p.add_argument("--max-scenes", type=int, default=None,
                   help="cap on test scenes per airport (default: the checkpoint's data.max_scenes_per_split)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from descent_pyg.training.evaluate import (
        Collected, evaluate_predictor, file_table, manoeuvre_table, markdown_table, model_from_checkpoint,
        turning_operation_table,
    )

    model, cfg = model_from_checkpoint(Path(args.checkpoint))
    if args.max_scenes is not None:
        if args.max_scenes < 1:
            raise DescentInputError(f"--max-scenes must be >= 1, got {args.max_scenes}", field="--max-scenes")
        cfg = replace(cfg, data=replace(cfg.data, max_scenes_per_split=args.max_scenes))
    airports = parse_airports(args.airport) if args.airport else list(cfg.data.airports)
    collect = Collected() if (args.export_predictions or args.plots) else None
    results = evaluate_predictor(model, cfg, Path(args.data_root), airports, args.focal, args.split, collect, args.batch_size)
    if collect is not None and args.export_predictions:
        collect.save_npz(Path(args.export_predictions))
    if collect is not None and args.plots:
        from descent_pyg.viz.predictions import plot_predictions

        plot_predictions(collect, Path(args.data_root), Path(args.plots))
    if args.json:
        print(json.dumps(results, sort_keys=True))
    else:
        print(markdown_table(results, args.focal, title=f"DESCENT on {args.split} (simulated traffic)"))
        print(manoeuvre_table(results, args.focal, title="by manoeuvre (all airports)"))
        print(turning_operation_table(results, args.focal, title="turning scenes by operation (all airports)"))
        print(file_table(results, args.focal, title="by track file (one hour each; all airports)"))
    return 0

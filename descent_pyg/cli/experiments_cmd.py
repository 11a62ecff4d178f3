"""``descent experiments ablation|multi --data-root R --out DIR --minutes M [--epochs E] [--resume]`` (simulated traffic)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from descent_pyg.cli.train_cmd import parse_overrides
from descent_pyg.core.airports import AIRPORTS, parse_airports
from descent_pyg.core.errors import DescentInputError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("experiments", help="sampler ablation and multi-airport runs (CPU-scale configs)")
    p.add_argument("which", choices=("ablation", "multi", "report", "coverage"),
                   help="report: markdown tables from <out>/*.json; coverage: how much of the focal agents' future "
                   "each sampler's context covers (writes <out>/coverage.json)")
    p.add_argument("--data-root", default=None, help="data root (ablation, multi)")
    p.add_argument("--out", required=True)
    p.add_argument("--minutes", type=float, default=5.0, help="training budget per model (a cap with --epochs)")
    p.add_argument("--epochs", type=int, default=None, help="the same number of epochs for every model")
    p.add_argument("--airport", nargs="+", default=None, help="ablation airports (default KBOS KSFO PANC)")
    p.add_argument("--sampler", nargs="+", choices=("prs", "radius", "topk"), default=None,
                   help="ablation samplers (default all three)")
    p.add_argument("--held-out", nargs="*", default=["KMDW", "PANC"], help="leave-one-out airports (multi; none: joint only)")
    p.add_argument("--no-joint", action="store_true", help="multi: skip the joint model (e.g. to run the held-out "
                   "models in another process on the same --out)")
    p.add_argument("--png", default=None, help="report: also write the validation-loss curves of every run here")
    p.add_argument("--single", nargs="*", default=None, metavar="ICAO",
                   help="multi: also train one model per airport (all ten when no code follows) on the same scenes")
    p.add_argument("--seed", type=int, default=None, help="training seed for every model (default: the config's); "
                   "use a separate --out per seed")
    p.add_argument("--every", type=int, default=1, help="coverage: use every N-th test scene")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config key of every model (e.g. train.lr_patience=3)")
    p.add_argument("--resume", action="store_true", help="continue each model from <out>/<run>/last.pt up to --epochs "
                   "instead of skipping finished runs; models already at the lr floor stay as they are")
    p.add_argument("--max-scenes", type=int, default=None, help="cap on scenes per airport and split (train and test)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from descent_pyg.reports import experiments as ex

    out = Path(args.out)
    if args.which == "report":
        load = lambda name: json.loads((out / name).read_text()) if (out / name).is_file() else None  # noqa: E731
        ablation, multi = load("ablation.json"), load("multi.json")
        print(ex.render_tables(ablation, multi))
        if args.png:
            ex.curves_png(ablation, multi, Path(args.png))
        return 0
    if args.data_root is None:
        raise DescentInputError("--data-root is required", field="--data-root")
    root = Path(args.data_root)
    overrides = {**parse_overrides(args.set), **({} if args.seed is None else {"train.seed": args.seed})}
    if args.which == "coverage":
        cov = {icao: ex.sampler_coverage(root, icao, tuple(args.sampler or ex.SAMPLER_NAMES), max_scenes=args.max_scenes,
                                         every=args.every)
               for icao in (parse_airports(args.airport) if args.airport else ex.ABLATION_AIRPORTS)}
        ex.merge_json(out / "coverage.json", cov, depth=1)
        print(json.dumps(cov, indent=1))
    elif args.which == "ablation":
        res = ex.run_ablation(root, out, args.minutes, parse_airports(args.airport) if args.airport else ex.ABLATION_AIRPORTS,
                              samplers=tuple(args.sampler or ex.SAMPLER_NAMES), max_scenes=args.max_scenes,
                              epochs=args.epochs, resume=args.resume, overrides=overrides)
        print("\n".join(ex.headline_rows(res)))
    else:
        res = ex.run_multi(root, out, args.minutes, parse_airports(args.held_out) if args.held_out else (),
                           max_scenes=args.max_scenes, epochs=args.epochs, joint=not args.no_joint,
                           single=() if args.single is None else (parse_airports(args.single) if args.single else AIRPORTS),
                           resume=args.resume, overrides=overrides)
        print(json.dumps({k: v for k, v in res.items() if k != "curve"}, default=str)[:2000])
    return 0

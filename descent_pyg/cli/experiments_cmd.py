"""``descent experiments``: the seeded, equal-epoch experiment grid on simulated traffic.

    descent experiments ablation|decoder|multi --data-root R --out O --seeds 1 2 3 [--epochs 5] [--jobs 2] [--plan [FILE]]
    descent experiments run --experiment E --scope S --cell C [--seed N] --data-root R --out O [--epochs 5]
    descent experiments coverage --data-root R --out O [--airport ...] [--every N]
    descent experiments merge --out O --results docs/results/experiments.json
    descent experiments report --results docs/results/experiments.json [--json] [--png F]
"""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path

from descent_pyg.cli.train_cmd import parse_overrides
from descent_pyg.core.errors import DescentInputError

log = logging.getLogger(__name__)
GRIDS = ("ablation", "decoder", "multi")
DEFAULT_RESULTS = "docs/results/experiments.json"


def register(sub: argparse._SubParsersAction) -> None:
    from descent_pyg.experiments.grid import DEFAULT_EPOCHS

    p = sub.add_parser("experiments", help="seeded experiments at a fixed epoch count: sampler ablation, map-context "
                       "control, decoder, multi-airport training; merge and report")
    p.add_argument("which", choices=GRIDS + ("run", "coverage", "merge", "report"),
                   help="a grid to run or plan (ablation, decoder, multi); run: one run of a grid; coverage: future "
                   "coverage of each sampler's context; merge: collect run results into one file; report: tables")
    p.add_argument("--data-root", default=None, help="Amelia-layout data root of every run (grids, run, coverage)")
    p.add_argument("--out", default=None, help="experiment folder: runs/<run id>/ per run, coverage.json")
    p.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3], help="training seeds (grids; one run per cell and seed)")
    p.add_argument("--epochs", type=int, default=DEFAULT_EPOCHS,
                   help=f"epochs every model trains (default {DEFAULT_EPOCHS}); no wall-clock budget")
    p.add_argument("--airport", nargs="+", default=None, help="airports of the ablation / decoder grid or of coverage")
    p.add_argument("--cell", nargs="+", default=None, help="cells to run (grids: a subset; run: exactly one)")
    p.add_argument("--jobs", type=int, default=1, help="grids: runs at a time on this machine")
    p.add_argument("--plan", nargs="?", const="-", default=None, metavar="FILE",
                   help="grids: print one self-contained command per run instead of running them (or write them to "
                   "FILE, one per line, for a job array) and exit")
    p.add_argument("--experiment", choices=GRIDS, default=None, help="run: the grid the run belongs to")
    p.add_argument("--scope", default=None, help="run: the airport (ablation, decoder) or 'multi'")
    p.add_argument("--seed", type=int, default=None, help="run: training seed (not for the baselines cell)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="grids, run, coverage: override a config key of every model (e.g. data.max_scenes_per_split=64); "
                   "recorded in each run's result")
    p.add_argument("--force", action="store_true", help="run: score again even when result.json exists")
    p.add_argument("--every", type=int, default=1, help="coverage: use every N-th test scene")
    p.add_argument("--results", default=DEFAULT_RESULTS, help=f"merge: file to write; report: file to read "
                   f"(default {DEFAULT_RESULTS})")
    p.add_argument("--json", action="store_true", help="report: print the paired differences as JSON instead of markdown")
    p.add_argument("--png", default=None, help="report: also write the PNG of the paired differences here")
    p.add_argument("--curves", default=None, help="report: also write the validation-loss curves of every run here (PNG)")
    p.set_defaults(func=run)


def _need(args: argparse.Namespace, *names: str) -> None:
    for name in names:
        if getattr(args, name.replace("-", "_")) is None:
            raise DescentInputError(f"is required for 'experiments {args.which}'", field=f"--{name}")


def _grid(args: argparse.Namespace) -> int:
    from descent_pyg.experiments import schedule
    from descent_pyg.experiments.grid import grid

    _need(args, "data-root", "out")
    specs = grid(args.which, args.seeds, args.airport, args.cell)
    lines = schedule.plan_lines(specs, Path(args.data_root), Path(args.out), args.epochs, args.set)
    if args.plan == "-":
        print("\n".join(lines))
        return 0
    if args.plan:
        Path(args.plan).write_text("\n".join(lines) + "\n")
        print(f"{len(lines)} runs written to {args.plan}; e.g. {schedule.slurm_hint(Path(args.plan), len(lines))}")
        return 0
    codes = schedule.run_parallel(specs, Path(args.data_root), Path(args.out), args.epochs, max(1, args.jobs), args.set)
    failed = {k: v for k, v in codes.items() if v != 0}
    print(json.dumps({"runs": len(codes), "failed": failed, "missing": schedule.missing_results(specs, Path(args.out))}))
    return 1 if failed else 0


def _run_one(args: argparse.Namespace) -> int:
    from descent_pyg.experiments.grid import spec
    from descent_pyg.experiments.runner import run_one

    _need(args, "experiment", "scope", "cell", "data-root", "out")
    if not args.cell or len(args.cell) != 1:
        raise DescentInputError("give exactly one cell", field="--cell")
    result = run_one(spec(args.experiment, args.scope, args.cell[0], args.seed), Path(args.data_root), Path(args.out),
                     args.epochs, force=args.force, extra=parse_overrides(args.set))
    print(json.dumps({"run": result["spec"]["run_id"], "status": result["status"]}))
    return 0


def run(args: argparse.Namespace) -> int:
    if args.which in GRIDS:
        return _grid(args)
    if args.which == "run":
        return _run_one(args)
    if args.which == "coverage":
        from descent_pyg.experiments.coverage import sampler_coverage
        from descent_pyg.experiments.grid import ABLATION_AIRPORTS
        from descent_pyg.experiments.merge import COVERAGE_FILE

        _need(args, "data-root", "out")
        cov = {icao.upper(): sampler_coverage(Path(args.data_root), icao.upper(), every=args.every,
                                              extra=parse_overrides(args.set))
               for icao in (args.airport or ABLATION_AIRPORTS)}
        path = Path(args.out) / COVERAGE_FILE
        path.parent.mkdir(parents=True, exist_ok=True)
        old = json.loads(path.read_text()) if path.is_file() else {}
        path.write_text(json.dumps({**old, **cov}, indent=1, sort_keys=True))
        print(json.dumps(cov, indent=1))
        return 0
    if args.which == "merge":
        from descent_pyg.experiments.merge import merge_runs, write_results

        _need(args, "out")
        merged = merge_runs(Path(args.out))
        write_results(merged, Path(args.results))
        print(json.dumps({"runs": len(merged["runs"]), "scene_sets": len(merged["scene_sets"]), "file": args.results}))
        return 0
    from descent_pyg.experiments.report import curves_png, paired_png, render_markdown, summary

    path = Path(args.results)
    if not path.is_file():
        raise DescentInputError("results file not found (write it with 'descent experiments merge')", file=path)
    try:
        results = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise DescentInputError(f"not JSON ({exc})", file=path) from None
    print(json.dumps(summary(results), indent=1) if args.json else render_markdown(results), end="" if not args.json else "\n")
    if args.png:
        paired_png(results, Path(args.png))
    if args.curves:
        curves_png(results, Path(args.curves))
    return 0

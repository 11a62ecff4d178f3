"""``descent alerts-eval``: replay a recorded root through the live path and score DESCENT's and constant
velocity's alerts against the true events.

and ``descent alerts-curves``: the operating curves of one airport from several such replays.

Example::

    descent alerts-eval --checkpoint run/best.pt --airport KMDW --data-root /tmp/inj --out-dir /tmp/alerts_eval
    descent alerts-curves --compliant /tmp/ae_compliant --injected /tmp/alerts_eval --out-dir /tmp/curves
"""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

from descent_pyg.cli.live_cmd import _common, live_config
from descent_pyg.core.errors import DescentInputError

# Successive replayed seconds predicted in one batch. Against one tick at a time it saved 13 % of the replay of
# 300 s of a simulated KMDW hour (48.1 -> 42.0 s on a loaded 2-core VM); other sizes were not measured.
BATCH_TICKS = 32


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("alerts-eval", help="replay recorded data through the live path; recall / precision / "
                       "warning time / false alerts of DESCENT and constant velocity")
    _common(p)
    p.add_argument("--out-dir", required=True, help="alerts_eval.json, alerts_eval.md and the PNGs")
    p.add_argument("--max-files", type=int, default=None, help="replay only the first N CSV files")
    p.add_argument("--max-seconds", type=int, default=None, help="replay only the first S seconds of each file")
    p.add_argument("--operating-points", nargs="+", default=[], metavar="P:N",
                   help="also score these settings of the alert logic in the same replay: joint probability P "
                        "(--min-probability) and N consecutive ticks (confirm_ticks), e.g. 0.3:1 0.7:2")
    p.add_argument("--batch-ticks", type=int, default=BATCH_TICKS,
                   help=f"predict this many successive seconds in one batch (default {BATCH_TICKS}; the alerts do "
                        "not depend on it, only the speed)")
    p.add_argument("--jobs", type=int, default=1,
                   help="replay the files in this many processes (default 1; the results do not depend on it)")
    use = p.add_mutually_exclusive_group()
    use.add_argument("--no-model", action="store_true",
                     help="replay constant velocity, the state logic and the recorded future only (no DESCENT: most "
                          "of a tick's time), e.g. for their false-warning rates over many hours")
    use.add_argument("--model-on-cautions", action="store_true",
                     help="as --no-model, plus the incursion alerts of 'state logic + descent', with DESCENT predicting "
                          "only the ticks where the state logic holds a caution (the same alerts as a replay "
                          "predicting every tick; its separation alerts, DESCENT's, are not scored)")
    p.add_argument("--no-figures", action="store_true", help="skip the PNGs")
    p.set_defaults(func=run_alerts_eval)

    c = sub.add_parser("alerts-curves", help="operating curves of one airport from alerts-eval reports: false "
                       "warnings from compliant roots, recall from error-injected ones; the chosen operating point")
    c.add_argument("--compliant", nargs="+", required=True, metavar="DIR[:NAME,...]",
                   help="alerts-eval output directories (or alerts_eval.json files) of roots without injected errors; "
                   "':NAME,...' takes only those predictors from one (each predictor is pooled over the reports "
                   "holding it)")
    c.add_argument("--injected", nargs="+", required=True, metavar="DIR[:NAME,...]",
                   help="alerts-eval outputs of error-injected roots (simulate --inject-errors), the same way")
    c.add_argument("--max-false-per-hour", type=float, default=1.0,
                   help="false-warning budget the operating point is chosen within (default 1 per hour)")
    c.add_argument("--out-dir", required=True, type=Path, help="operating_curves.json, .md and one PNG per kind")
    c.set_defaults(func=run_alerts_curves)


def run_alerts_eval(args: argparse.Namespace) -> int:
    from descent_pyg.live.alert_eval import (EVERY_TICK, NO_MODEL, ON_CAUTIONS, OperatingPoint, ReplayStopped, RuntimeSpec,
                                             replay_root, replay_root_parallel)
    from descent_pyg.live.alert_report import write_report
    from descent_pyg.live.runtime import load_runtime

    if args.data_root is None:
        raise DescentInputError("--data-root is required (the recorded root to replay)", field="--data-root")
    for name in ("max_files", "max_seconds", "batch_ticks", "jobs"):
        if getattr(args, name) is not None and getattr(args, name) < 1:
            raise DescentInputError(f"--{name.replace('_', '-')} must be >= 1", field=f"--{name.replace('_', '-')}")
    points = [OperatingPoint.parse(text) for text in args.operating_points]
    root = Path(args.data_root)

    def stop(signum: int, frame: object) -> None:  # wherever the replay is: it ends as a whole, scoring nothing
        raise ReplayStopped(f"stopped by a signal ({signal.Signals(signum).name})")

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, stop)
    spec = RuntimeSpec(Path(args.checkpoint), args.airport, root, live_config(args), args.threads)
    model = NO_MODEL if args.no_model else ON_CAUTIONS if args.model_on_cautions else EVERY_TICK

    try:
        rt = load_runtime(spec.checkpoint, spec.airport, root, spec.live, spec.threads)
        if args.jobs > 1:
            replays = replay_root_parallel(spec, root, args.jobs, args.max_files, args.max_seconds, points,
                                           args.batch_ticks, model)
        else:
            replays = replay_root(rt, root, args.max_files, args.max_seconds, points, args.batch_ticks, model)
    except ReplayStopped as stopped:
        print(f"descent alerts-eval: {stopped}; nothing written", file=sys.stderr)
        return 130
    out = Path(args.out_dir)
    write_report(rt, replays, out, figures=not args.no_figures)
    print((out / "alerts_eval.md").read_text())
    return 0


def run_alerts_curves(args: argparse.Namespace) -> int:
    import json

    from descent_pyg.live.alert_curves import choose, combine, load_report, markdown, parse_source
    from descent_pyg.live.alert_plots import curve_png
    from descent_pyg.live.alerts import KINDS

    if not args.max_false_per_hour >= 0:
        raise DescentInputError("--max-false-per-hour must be >= 0", field="--max-false-per-hour")
    compliant = [load_report(*parse_source(p)) for p in args.compliant]
    injected = [load_report(*parse_source(p)) for p in args.injected]
    curves = {kind: combine(compliant, injected, kind) for kind in KINDS}
    chosen = {kind: choose(curves[kind], args.max_false_per_hour) for kind in KINDS}
    airport = compliant[0]["info"]["airport"]
    sources = {"compliant": [r["_path"] for r in compliant], "injected": [r["_path"] for r in injected]}
    out = args.out_dir
    out.mkdir(parents=True, exist_ok=True)
    pngs = {kind: str(curve_png(curves[kind], kind, out / f"curve_{kind}.png")) for kind in KINDS}
    report = {"airport": airport, "max_false_per_hour": args.max_false_per_hour, "sources": sources,
              "curves": curves, "chosen": chosen, "figures": pngs}
    (out / "operating_curves.json").write_text(json.dumps(report, indent=1, sort_keys=True))
    text = markdown(airport, curves, chosen, args.max_false_per_hour, sources)
    (out / "operating_curves.md").write_text(text)
    print(text)
    return 0

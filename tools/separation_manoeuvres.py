"""Separation events by manoeuvre: ``python tools/separation_manoeuvres.py --report DIR --data-root ROOT``.

Reads ``DIR/alerts_eval.json`` (a ``descent alerts-eval`` replay of ``ROOT``) and prints, per manoeuvre of the
pair (:mod:`descent_pyg.live.manoeuvres`), the separation events, those each predictor warned at least
``--lead-s`` ahead, and each predictor's false separation warnings.
"""

import argparse
import json
from pathlib import Path

from descent_pyg.live.manoeuvres import by_manoeuvre, markdown


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--report", required=True, help="a descent alerts-eval --out-dir")
    p.add_argument("--data-root", required=True, help="the Amelia root that was replayed")
    p.add_argument("--predictors", nargs="+", default=["descent", "constant_velocity", "recorded future"])
    p.add_argument("--lead-s", type=int, default=10, help="a warning at least this far ahead counts")
    args = p.parse_args()
    report = json.loads((Path(args.report) / "alerts_eval.json").read_text())
    predictors = [name for name in args.predictors if name in report["metrics"]]
    print(markdown(by_manoeuvre(report, Path(args.data_root), predictors, args.lead_s), predictors, args.lead_s), end="")


if __name__ == "__main__":
    main()

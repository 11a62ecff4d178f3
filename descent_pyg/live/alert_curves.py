"""Operating curves of one airport across ``alerts-eval`` replays, and the operating point chosen from them.

Compliant roots (no injected errors: every warning is false) give the false warnings per hour; error-injected
roots give recall and reaction delay. :func:`combine` pools the per-threshold points of each
``alerts_eval.json`` (:func:`~descent_pyg.live.alert_scores.operating_curve`): false warnings and hours are
summed over the compliant reports, caught events and events over the injected ones, and the reaction delays of
the timed incursions are pooled before their median is taken. :func:`choose` picks, per predictor, the threshold
with the highest recall before onset among those within the false-warning budget (then the shortest reaction delay).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from descent_pyg.core.errors import DescentInputError
from descent_pyg.live.alert_scores import poisson_rate, wilson

RECALL_KEYS = ("recall_before_onset", "recall_at_5s", "recall_at_10s")


def parse_source(text: str) -> Tuple[Path, Optional[List[str]]]:
    """``DIR`` or ``DIR:NAME[,NAME...]`` (a report and the predictors to take from it; all without names)."""
    head, sep, tail = text.rpartition(":")
    if sep and head and tail and "/" not in tail:
        names = [n.strip() for n in tail.split(",") if n.strip()]
        if names:
            return Path(head), names
    return Path(text), None


def load_report(path: Path, only: Optional[Sequence[str]] = None) -> Dict[str, object]:
    """An ``alerts_eval.json`` (or the directory holding it); with ``only``, its curves of those predictors alone
    (each must be in the report)."""
    file = path / "alerts_eval.json" if path.is_dir() else path
    try:
        report = json.loads(file.read_text())
    except FileNotFoundError:
        raise DescentInputError("no alerts_eval.json (write it with descent alerts-eval)", file=file) from None
    except json.JSONDecodeError as exc:
        raise DescentInputError(f"not JSON ({exc.msg})", file=file, row=exc.lineno) from None
    for key in ("info", "operating_curves"):
        if key not in report:
            raise DescentInputError(f"no {key!r} (written by an older descent alerts-eval?)", file=file,
                                    field=key)
    if only is not None:
        for kind, per in report["operating_curves"].items():
            missing = [n for n in only if n not in per]
            if missing:
                raise DescentInputError(f"no predictor {missing[0]!r} in the report (it holds {sorted(per)})",
                                        file=file, field=f"operating_curves.{kind}")
            report["operating_curves"][kind] = {n: per[n] for n in only}
    report["_path"] = str(file) + ("" if only is None else ":" + ",".join(only))
    return report


def _airport(reports: Sequence[Mapping[str, object]]) -> str:
    airports = {r["info"]["airport"] for r in reports}
    if len(airports) != 1:
        raise DescentInputError(f"the reports are of several airports {sorted(airports)}: combine one airport at a time",
                                field="airport")
    return airports.pop()


def _by_threshold(points: Sequence[Mapping[str, object]]) -> Dict[Optional[float], Mapping[str, object]]:
    return {p["threshold"]: p for p in points}


def combine(compliant: Sequence[Mapping[str, object]], injected: Sequence[Mapping[str, object]],
            kind: str) -> Dict[str, List[Dict[str, object]]]:
    """``{predictor: [point per threshold]}`` of ``kind``: false warnings per hour (with its Poisson interval)
    from ``compliant``, recall before onset and at 5 s / 10 s lead (with the Wilson interval of the first) and
    the median reaction delay from ``injected``. Each predictor is pooled over the reports that hold it (one
    replay may hold DESCENT, another the baselines: :func:`load_report`'s ``only``), and is kept where at least one
    compliant and one injected report do; only the thresholds all of those reports hold are kept."""
    if not compliant or not injected:
        raise DescentInputError("need at least one compliant and one error-injected alerts_eval.json", field="--compliant")
    _airport([*compliant, *injected])
    curves: Dict[str, List[Dict[str, object]]] = {}
    names = set().union(*(set(r["operating_curves"][kind]) for r in [*compliant, *injected]))
    for name in sorted(names):
        comp_r = [_by_threshold(r["operating_curves"][kind][name]) for r in compliant if name in r["operating_curves"][kind]]
        inj_r = [_by_threshold(r["operating_curves"][kind][name]) for r in injected if name in r["operating_curves"][kind]]
        if not comp_r or not inj_r:
            continue
        thresholds = set.intersection(*(set(t) for t in [*comp_r, *inj_r]))
        points = []
        for q in sorted(thresholds, key=lambda v: -1.0 if v is None else v):
            comp = [by_q[q] for by_q in comp_r]
            inj = [by_q[q] for by_q in inj_r]
            false = sum(int(p["false_warnings"]) for p in comp)
            hours = sum(float(p["hours"]) for p in comp)
            events = sum(int(p["events"]) for p in inj)
            row: Dict[str, object] = {"threshold": q, "false_warnings": false, "hours": hours,
                                      "false_rate": poisson_rate(false, hours), "events": events}
            row["false_warnings_per_hour"] = row["false_rate"]["per_hour"]
            for key in RECALL_KEYS:
                caught = sum(round((p[key] or 0.0) * int(p["events"])) for p in inj)
                row[key] = caught / events if events else None
                if key == "recall_before_onset":
                    row["caught_before_onset"] = caught
                    row["recall_lo"], row["recall_hi"] = wilson(caught, events)
            delays = [d for p in inj for d in p.get("reaction_delays_s", [])]
            row["timed_events"] = sum(int(p.get("timed_events", 0)) for p in inj)
            row["median_reaction_delay_s"] = float(np.median(delays)) if delays else None
            seen = [d for p in inj for d in p.get("reaction_delays_seen_s", [])]
            row["median_reaction_delay_seen_s"] = float(np.median(seen)) if seen else None
            points.append(row)
        curves[name] = points
    return curves


def choose(curves: Mapping[str, Sequence[Mapping[str, object]]], max_false_per_hour: float) -> Dict[str, Optional[Mapping]]:
    """Per predictor, the point with the highest recall before onset whose false warnings per hour are within
    ``max_false_per_hour`` (ties: the shorter median reaction delay, then fewer false warnings, then the higher
    threshold); ``None`` when none is."""
    out: Dict[str, Optional[Mapping]] = {}
    for name, points in curves.items():
        ok = [p for p in points if p["false_warnings_per_hour"] is not None
              and p["false_warnings_per_hour"] <= max_false_per_hour]
        out[name] = max(ok, key=lambda p: (p["recall_before_onset"] or 0.0, -_delay(p), -p["false_warnings_per_hour"],
                                           -1.0 if p["threshold"] is None else p["threshold"])) if ok else None
    return out


def _delay(point: Mapping[str, object]) -> float:
    """The point's median reaction delay (s; the longest where it has none, e.g. separation points)."""
    delay = point.get("median_reaction_delay_s")
    return float("inf") if delay is None else float(delay)


def _fmt(v: object, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def markdown(airport: str, curves: Mapping[str, Mapping[str, Sequence[Mapping]]],
             chosen: Mapping[str, Mapping[str, Optional[Mapping]]], max_false_per_hour: float,
             sources: Mapping[str, Sequence[str]]) -> str:
    """The per-threshold tables and the chosen points of every kind."""
    lines = [f"# Operating curves, {airport}", "",
             f"False warnings from {', '.join(sources['compliant'])}; recall and reaction delay from "
             f"{', '.join(sources['injected'])}. Threshold `-`: the entry's stages as replayed (rule-based).", ""]
    for kind, per_name in curves.items():
        lines += [f"## {kind}", "",
                  "| predictor | threshold | false warnings / h [95 %] (count / hours) | recall before onset [95 %] "
                  "(caught / events) | at 5 s | at 10 s | median reaction delay s (timed) | after sight s |",
                  "|---|---|---|---|---|---|---|---|"]
        for name, points in per_name.items():
            for p in points:
                fr = p["false_rate"]
                lines.append(
                    f"| {name} | {_fmt(p['threshold'], 'g')} | {_fmt(fr['per_hour'], '.2f')} "
                    f"[{_fmt(fr['per_hour_lo'], '.2f')}, {_fmt(fr['per_hour_hi'], '.2f')}] ({p['false_warnings']} / "
                    f"{p['hours']:.1f}) | {_fmt(p['recall_before_onset'], '.3f')} [{_fmt(p['recall_lo'], '.3f')}, "
                    f"{_fmt(p['recall_hi'], '.3f')}] ({p['caught_before_onset']} / {p['events']}) | "
                    f"{_fmt(p['recall_at_5s'], '.3f')} | {_fmt(p['recall_at_10s'], '.3f')} | "
                    f"{_fmt(p['median_reaction_delay_s'], '.1f')} ({p['timed_events']}) | "
                    f"{_fmt(p.get('median_reaction_delay_seen_s'), '.1f')} |")
        lines += ["", f"Chosen (highest recall before onset, then shortest median reaction delay, with at most "
                  f"{max_false_per_hour:g} false warning(s) per hour):",
                  ""]
        for name, p in chosen[kind].items():
            lines.append(f"- {name}: " + ("no threshold within the budget" if p is None else
                                          f"threshold {_fmt(p['threshold'], 'g')}: {p['false_warnings_per_hour']:.2f} "
                                          f"false warnings / h, recall before onset {_fmt(p['recall_before_onset'], '.3f')}, "
                                          f"median reaction delay {_fmt(p['median_reaction_delay_s'], '.1f')} s"))
        lines.append("")
    return "\n".join(lines)

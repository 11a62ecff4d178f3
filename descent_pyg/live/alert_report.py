"""The ``descent alerts-eval`` report: metrics JSON, a Markdown table and the figures."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Dict, List, Mapping, Optional, Sequence

import numpy as np

from descent_pyg.live.alert_eval import (LEADS_S, RECORDED_FUTURE, STATE_LOGIC, Replay, decision_leads, incursion_causes, metrics,
                                         match, point_metrics)
from descent_pyg.live.alert_plots import all_pngs, curve_png
from descent_pyg.live.alert_scores import (CURVE_THRESHOLDS, LOCK_ONLY, SHARED, incursion_timing, operating_curve,
                                          with_intervals)
from descent_pyg.live.alerts import KINDS, STAGES, WARNING
from descent_pyg.live.runtime import CV_NAME, MODEL_NAME, Runtime


def _cell(v: object, fmt: str) -> str:
    return "–" if v is None else format(v, fmt)


def _leads_header() -> str:
    return " | ".join(f"recall @{lead} s" for lead in LEADS_S)


def _recall_cells(row: Mapping[str, object]) -> str:
    return " | ".join(_cell(row[f"recall_at_{lead}s"], ".2f") for lead in LEADS_S)


def _cause_lines(causes: Mapping[str, Mapping[str, Mapping]]) -> List[str]:
    """The incursion recall table by the side file's cause (no lines when there is none)."""
    if not causes:
        return []
    lines = ["", "Runway incursions by cause (side file; \"none\": found in the tracks only):", "",
             f"| cause | predictor | events | caught | {_leads_header()} | median warning |",
             "|---|---|---|---|" + "---|" * len(LEADS_S) + "---|"]
    for cause in next(iter(causes.values())):
        for name, per_cause in causes.items():
            r = per_cause[cause]
            lines.append(f"| {cause} | {_name(name)} | {r['events']} | {r['caught']} | {_recall_cells(r)} | "
                         f"{_cell(r['median_warning_s'], '.0f')} s |")
    return lines


def _decision_lines(decided: Mapping[str, Mapping[str, object]]) -> List[str]:
    """How long before its onset each injected incursion was decided (no lines when the side file does not say)."""
    if not decided:
        return []
    leads = " | ".join(f"decided ≥ {lead} s ahead" for lead in LEADS_S)
    lines = ["", "When the injected incursions were decided (side file `decided_t`). Before that second the errant agent "
             "moves as compliant traffic in its place does, so a share here bounds the recall at that lead of any predictor "
             "that sees only the past and does not also alert on that compliant traffic:", "",
             f"| cause | events | {leads} | median |", "|---|---|" + "---|" * len(LEADS_S) + "---|"]
    for cause, r in decided.items():
        cells = " | ".join(_cell(r[f"share_decided_{lead}s_ahead"], ".2f") for lead in LEADS_S)
        lines.append(f"| {cause} | {r['events']} | {cells} | {_cell(r['median_decision_lead_s'], '.0f')} s |")
    return lines


def _points_lines(points: Mapping[str, Mapping[str, Mapping[str, Mapping]]]) -> List[str]:
    """Recall and false alerts per extra operating point, kind and predictor (no lines when there is none)."""
    if not points:
        return []
    lines = ["", "Other operating points of the alert logic (same replay):", "",
             f"| kind | operating point | predictor | alerts | {_leads_header()} | false alerts / h |",
             "|---|---|---|---|" + "---|" * len(LEADS_S) + "---|"]
    for kind in KINDS:
        for label, table in points.items():
            for name, per_kind in table.items():
                if kind not in per_kind:
                    continue
                r = per_kind[kind]
                lines.append(f"| {kind} | {label} | {_name(name)} | {r['alerts']} | {_recall_cells(r)} | "
                             f"{_cell(r['false_alerts_per_hour'], '.1f')} |")
    return lines


LOCK_NOTE = {SHARED: "both on the runway in the tracks", LOCK_ONLY: "only the side file: never on it together"}


def _warning_lines(table: Mapping[str, Mapping[str, Mapping]], timing: Mapping[str, Mapping[str, object]]) -> List[str]:
    """Warnings only: false warnings per hour with their count and 95 % interval; the incursions' timing."""
    lines = ["", "Warnings (the stage an operator hears; false: episodes matching no event, 95 % Poisson interval):", "",
             "| kind | predictor | events | warnings | recall @10 s [95 % Wilson] | false warnings | false warnings / h [95 %] |",
             "|---|---|---|---|---|---|---|"]
    for kind in KINDS:
        for name, per_kind in table.items():
            if kind not in per_kind:  # an entry not scored on this kind (incursions only)
                continue
            r, fr = per_kind[kind], per_kind[kind]["false_rate"]
            lines.append(f"| {kind} | {_name(name)} | {r['events']} | {r['alerts']} | {_cell(r['recall_at_10s'], '.2f')} "
                         f"[{_cell(r['recall_at_10s_lo'], '.2f')}, {_cell(r['recall_at_10s_hi'], '.2f')}] | {fr['count']} | "
                         f"{_cell(fr['per_hour'], '.1f')} [{_cell(fr['per_hour_lo'], '.1f')}, {_cell(fr['per_hour_hi'], '.1f')}] |")
    if timing:
        lines += ["", "Injected incursions at the warning stage (reaction delay: first warning - side file `decided_t`; "
                  "after sight: first warning - the later of `decided_t` and the second both agents had been in the feed "
                  "for the minimum history):", "",
                  "| predictor | incursions | events | warned before onset [95 % Wilson] | median warning | median reaction delay "
                  "| after sight |",
                  "|---|---|---|---|---|---|---|"]
        for name, row in timing.items():
            parts = [("all", row)] + [(f"{label} ({LOCK_NOTE[label]})", r) for label, r in row["by_source"].items()]
            for label, r in parts:
                lines.append(f"| {_name(name)} | {label} | {r['events']} | {r['warned_before_onset']} "
                             f"({_cell(r['share_warned'], '.2f')}) [{_cell(r['share_lo'], '.2f')}, {_cell(r['share_hi'], '.2f')}] | "
                             f"{_cell(r['median_warning_s'], '.0f')} s | {_cell(r['median_reaction_delay_s'], '.0f')} s | "
                             f"{_cell(r.get('median_reaction_delay_seen_s'), '.0f')} s |")
    return lines


def _name(name: str) -> str:
    return f"{name} (reference)" if name == RECORDED_FUTURE else name


def markdown(table: Mapping[str, Mapping[str, Mapping]], info: Mapping[str, object],
             causes: Optional[Mapping[str, Mapping[str, Mapping]]] = None,
             points: Optional[Mapping[str, Mapping[str, Mapping[str, Mapping]]]] = None,
             decided: Optional[Mapping[str, Mapping[str, object]]] = None,
             warning: Optional[Mapping[str, Mapping[str, Mapping]]] = None,
             timing: Optional[Mapping[str, Mapping[str, object]]] = None) -> str:
    """The alert table, one row per kind and predictor (then the incursions by cause, when they were decided
    and the other operating points, where given). The recorded future's rows are a reference (:class:`~descent_pyg.live.alert_eval.RecordedFuture`)."""
    lines = [f"# alerts-eval {info['airport']}: {info['hours']:.2f} h replayed, {info['files']} file(s)", "",
             f"| kind | predictor | events | alerts | {_leads_header()} | precision | median warning | false alerts / h |",
             "|---|---|---|---|" + "---|" * len(LEADS_S) + "---|---|---|"]
    for kind in KINDS:
        for name, per_kind in table.items():
            if kind not in per_kind:
                continue
            r = per_kind[kind]
            lines.append(f"| {kind} | {_name(name)} | {r['events']} | {r['alerts']} | {_recall_cells(r)} | {_cell(r['precision'], '.2f')} | "
                         f"{_cell(r['median_warning_s'], '.0f')} s | {_cell(r['false_alerts_per_hour'], '.1f')} |")
    lines += _warning_lines(warning, timing or {}) if warning else []
    lines += _cause_lines(causes or {})
    lines += _decision_lines(decided or {})
    lines += _points_lines(points or {})
    lines += ["", f"Recorded future: each tick's agents with their recorded next {info['horizon_s']} s as one certain mode, "
              "through the same alert logic; what it misses or raises falsely is the alert logic's and the event "
              "definitions' share, not prediction error.",
              "", f"DESCENT predicted {info.get('model_ticks', 0)} of {info.get('ticks', 0)} ticks. "
              f"Tick latency (every predictor replayed, one scene build): median {info['tick_median_s']:.3f} s, "
              f"p95 {info['tick_p95_s']:.3f} s. Events without {info['min_history_s']} s of both tracks before "
              f"them (not scored): {info['unwarnable_events']}."]
    return "\n".join(lines) + "\n"


def _thresholds(name: str) -> Sequence[float]:
    """Warning thresholds of a predictor's curve: none (its stages as replayed) for the rule-based entries."""
    return () if name in (RECORDED_FUTURE, STATE_LOGIC) else CURVE_THRESHOLDS


def episode_records(replays: Sequence[Replay], horizon: int) -> Dict[str, List[Dict[str, object]]]:
    """Every true event with each predictor's warning time per stage (``warning_s``: ``{stage: {predictor: s or
    None}}``), and every alert episode with whether it matched an event (``matched``: ``{stage: bool}``), each
    with its file: what a post-hoc analysis (by manoeuvre, by place) reads without replaying."""
    events: List[Dict[str, object]] = []
    alerts: List[Dict[str, object]] = []
    for r in replays:
        scored = {stage: match(r, horizon, stage) for stage in STAGES}
        for k, e in enumerate(r.events):
            events.append({**e.record(), "file": r.file.name,
                           "warning_s": {stage: scored[stage]["matches"][k].warning for stage in STAGES}})
        for name, episodes in r.alerts.items():
            for a in episodes:
                alerts.append({"predictor": name, "file": r.file.name, "id": a.id, "kind": a.kind,
                               "agents": list(a.agents), "runway": a.runway or None, "first_t": int(a.first_t),
                               "first_warning_t": a.first_warning_t, "closed_t": a.closed_t,
                               "max_probability": round(float(a.max_prob), 3),
                               "x_m": round(float(a.xy[0]), 1), "y_m": round(float(a.xy[1]), 1),
                               "matched": {stage: a.id in scored[stage]["matched_alerts"][name] for stage in STAGES}})
    return {"events": events, "alerts": alerts}


def write_report(rt: Runtime, replays: Sequence[Replay], out_dir: Path, figures: bool = True) -> Dict[str, object]:
    """Write ``alerts_eval.json``, ``alerts_eval.md`` (and the PNGs) under ``out_dir``; returns the JSON content."""
    out_dir.mkdir(parents=True, exist_ok=True)
    horizon = rt.cfg.scenes.fut_len
    table = metrics(replays, horizon)
    causes = incursion_causes(replays, horizon)
    points = point_metrics(replays, horizon)
    decided = decision_leads(replays)
    warning = with_intervals(metrics(replays, horizon, stage=WARNING))
    timing = incursion_timing(replays, horizon)
    names = list(replays[0].alerts) if replays else []
    curves = {kind: {name: operating_curve(replays, horizon, name, kind, _thresholds(name)) for name in names
                     if kind in replays[0].kinds(name)} for kind in KINDS}
    ticks = np.array([s for r in replays for s in r.tick_s]) if replays else np.zeros(1)
    info = {"airport": rt.icao, "files": len(replays), "hours": sum(r.seconds for r in replays) / 3600.0,
            "horizon_s": horizon, "min_history_s": rt.cfg.scenes.min_valid_points,
            "unwarnable_events": sum(not e.warnable for r in replays for e in r.events),
            "tick_median_s": float(np.median(ticks)), "tick_p95_s": float(np.quantile(ticks, 0.95)),
            "model_ticks": sum(r.model_ticks for r in replays),
            "ticks": sum(r.seconds for r in replays),
            "event_sources": {s: sum(e.source == s for r in replays for e in r.events)
                              for s in ("tracks", "both", "side_file")}}
    report = {"info": info, "metrics": table, "metrics_warning": warning, "incursion_timing": timing,
              "operating_curves": curves, "incursions_by_cause": causes, "incursion_decision_leads": decided,
              "operating_points": points,
              **episode_records(replays, horizon)}
    if figures and replays:
        shown = MODEL_NAME if MODEL_NAME in replays[0].alerts else CV_NAME  # --no-model replays have no DESCENT
        report["figures"] = all_pngs(replays, rt.airfield, out_dir, shown, horizon)
        report["figures"].update({f"curve_{kind}": str(curve_png(curves[kind], kind, out_dir / f"alerts_curve_{kind}.png"))
                                  for kind in KINDS})
    (out_dir / "alerts_eval.json").write_text(json.dumps(report, indent=1, sort_keys=True))
    (out_dir / "alerts_eval.md").write_text(markdown(table, info, causes, points, decided, warning, timing))
    return report

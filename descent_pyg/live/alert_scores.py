"""Scores of ``descent alerts-eval`` that operators use: warnings per incursion, false warnings with intervals,
and operating curves.

- Per injected incursion (warnable, side file with ``decided_t``) and predictor, at the warning stage:
  *warning time* (onset - first warning tick), *reaction delay* (first warning tick - ``decided_t``: how long
  after the error became a fact the warning came; the physical limit is 0), *reaction delay after sight* (first
  warning tick - ``seen_t``, the later of the decision and the second both agents had been in the feed for the
  scenes' minimum history: the limit of any logic reading the feed) and *warned before onset*
  (a warning tick before the onset second), also split by whether the tracks show the two agents on the runway
  together (``SHARED``) or only the side file names the incursion (``LOCK_ONLY``). Shares carry Wilson 95 %
  intervals with their counts.
- False alerts are alert episodes (what a controller hears once) that match no event; their rate per hour
  carries an exact (Garwood) Poisson 95 % interval with its count and hours.
- Operating curves (:func:`operating_curve`): a warning threshold ``q`` re-stages each episode post hoc (a tick
  is a warning tick when its probability is at least ``q``); the episodes themselves and their cautions stay as
  replayed, so one replay gives the whole curve of recall before onset against false warnings per hour.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
from scipy.stats import chi2

from descent_pyg.live.alert_eval import Replay, match, metrics
from descent_pyg.live.alerts import CAUTION, INCURSION, WARNING, Alert

Z95 = 1.959963984540054
CURVE_THRESHOLDS = (0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 1.0)


def wilson(k: int, n: int, z: float = Z95) -> Tuple[Optional[float], Optional[float]]:
    """Wilson score interval of a share ``k / n`` (``(None, None)`` when ``n == 0``)."""
    if n == 0:
        return None, None
    p = k / n
    den = 1.0 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return max(0.0, mid - half), min(1.0, mid + half)


def poisson_rate(count: int, hours: float) -> Dict[str, Optional[float]]:
    """``{count, hours, per_hour, per_hour_lo, per_hour_hi}``: exact (Garwood) 95 % interval of a rate."""
    if hours <= 0:
        return {"count": count, "hours": hours, "per_hour": None, "per_hour_lo": None, "per_hour_hi": None}
    lo = 0.0 if count == 0 else float(chi2.ppf(0.025, 2 * count)) / 2.0
    hi = float(chi2.ppf(0.975, 2 * count + 2)) / 2.0
    return {"count": count, "hours": hours, "per_hour": count / hours, "per_hour_lo": lo / hours, "per_hour_hi": hi / hours}


# Injected incursions by what the tracks show (TrueEvent.source): "shared", the entrant and the other agent on the
# runway together (found in the tracks, a conflict on the runway); "lock only", only the side file names it (the
# take-off or landing in the entrant's way never shared the runway with it at one second: an entry just behind a
# landing roll, or a crossing of a departure runway that the departure enters as the entrant leaves).
SHARED, LOCK_ONLY = "shared", "lock only"


def timing_rows(records: Sequence[Dict[str, object]], names: Sequence[str]) -> Dict[str, Dict[str, object]]:
    """``{predictor: {events, warned_before_onset, share_warned, share_lo, share_hi, median_warning_s,
    median_reaction_delay_s, reaction_delays_s, median_reaction_delay_seen_s, reaction_delays_seen_s, by_source}}``
    of incursion records ``{t, decided_t, seen_t, source, warning: {predictor: s or None}}`` (as
    :func:`incursion_timing` builds them, or as ``alerts_eval.json``'s events hold them under
    ``warning_s["warning"]``; a record without ``seen_t`` counts in no delay after sight). ``by_source``: the same
    for the ``SHARED`` and ``LOCK_ONLY`` incursions."""
    out: Dict[str, Dict[str, object]] = {}
    for name in names:
        row = _timing_row(records, name)
        row["by_source"] = {label: _timing_row([r for r in records if (r["source"] == "side_file") == (label == LOCK_ONLY)], name)
                            for label in (SHARED, LOCK_ONLY)}
        out[name] = row
    return out


def _timing_row(records: Sequence[Dict[str, object]], name: str) -> Dict[str, object]:
    warned = [r for r in records if r["warning"][name] is not None]
    before = sum(r["warning"][name] > 0 for r in warned)
    delays = [int(r["t"] - r["warning"][name] - r["decided_t"]) for r in warned]
    seen = [int(r["t"] - r["warning"][name] - r["seen_t"]) for r in warned if r.get("seen_t") is not None]
    lo, hi = wilson(before, len(records))
    return {"events": len(records), "warned_before_onset": before,
            "share_warned": before / len(records) if records else None, "share_lo": lo, "share_hi": hi,
            "median_warning_s": float(np.median([r["warning"][name] for r in warned])) if warned else None,
            "median_reaction_delay_s": float(np.median(delays)) if delays else None,
            "reaction_delays_s": sorted(delays),
            "median_reaction_delay_seen_s": float(np.median(seen)) if seen else None,
            "reaction_delays_seen_s": sorted(seen)}


def incursion_timing(replays: Sequence[Replay], horizon: int) -> Dict[str, Dict[str, object]]:
    """:func:`timing_rows` over the warnable incursions whose side file gives ``decided_t`` (``{}`` when none
    does), at the warning stage."""
    scored = [match(r, horizon, WARNING) for r in replays]
    records = [{"t": m.event.t, "decided_t": m.event.decided_t, "seen_t": m.event.seen_t, "source": m.event.source,
                "warning": m.warning}
               for s in scored for m in s["matches"]
               if m.event.kind == INCURSION and m.event.warnable and m.event.decided_t is not None]
    return timing_rows(records, list(replays[0].alerts)) if records else {}


def with_intervals(table: Dict[str, Dict[str, Dict]]) -> Dict[str, Dict[str, Dict]]:
    """``metrics`` rows plus the false alerts' Poisson interval and recall's Wilson interval at 10 s."""
    out: Dict[str, Dict[str, Dict]] = {}
    for name, per_kind in table.items():
        out[name] = {}
        for kind, row in per_kind.items():
            caught = round((row["recall_at_10s"] or 0.0) * row["events"])
            lo, hi = wilson(caught, row["events"])
            out[name][kind] = {**row, "false_rate": poisson_rate(row["false_alerts"], row["hours"]),
                               "recall_at_10s_lo": lo, "recall_at_10s_hi": hi}
    return out


def restage(alert: Alert, threshold: float) -> Alert:
    """The episode with its ticks re-staged: a warning tick from probability ``threshold``."""
    hist = [(t, tc, p, WARNING if p >= threshold else CAUTION) for t, tc, p, _ in alert.history]
    first = next((h[0] for h in hist if h[3] == WARNING), None)
    return dataclasses.replace(alert, history=hist, stage=WARNING if first is not None else CAUTION,
                               first_warning_t=first)


def operating_curve(replays: Sequence[Replay], horizon: int, name: str, kind: str,
                    thresholds: Sequence[float] = CURVE_THRESHOLDS, leads: Sequence[int] = (5, 10)) -> List[Dict]:
    """Per warning threshold: recall before onset (a warning tick ahead of it), at each lead, and false warnings
    per hour of predictor ``name`` for ``kind``; as replayed (one point) where ``thresholds`` is empty.

    Incursion points also carry the median reaction delay and the warned-before-onset count over the incursions
    whose side file says when they were decided (:func:`incursion_timing`, at that threshold)."""
    points = []
    for q in thresholds or [None]:
        reps = [dataclasses.replace(r, alerts={name: [a if q is None else restage(a, q) for a in r.alerts[name]]})
                for r in replays]
        row = metrics(reps, horizon, tuple(sorted({1, *leads})), stage=WARNING)[name][kind]
        timing = incursion_timing(reps, horizon).get(name, {}) if kind == INCURSION else {}
        points.append({"threshold": q, "recall_before_onset": row["recall_at_1s"],
                       **{f"recall_at_{lead}s": row[f"recall_at_{lead}s"] for lead in leads},
                       "false_warnings_per_hour": row["false_alerts_per_hour"], "false_warnings": row["false_alerts"],
                       "hours": row["hours"], "events": row["events"],
                       "median_reaction_delay_s": timing.get("median_reaction_delay_s"),
                       "reaction_delays_s": timing.get("reaction_delays_s", []),
                       "median_reaction_delay_seen_s": timing.get("median_reaction_delay_seen_s"),
                       "reaction_delays_seen_s": timing.get("reaction_delays_seen_s", []),
                       "timed_events": timing.get("events", 0), "warned_before_onset": timing.get("warned_before_onset", 0)})
    return points

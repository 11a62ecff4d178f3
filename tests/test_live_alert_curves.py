"""Operating curves pooled over alerts-eval reports, and the operating point chosen within a false-warning budget."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from descent_pyg.core.errors import DescentInputError
from descent_pyg.live.alert_curves import choose, combine, load_report, parse_source
from descent_pyg.live.alerts import INCURSION


def _point(q, false, hours, events, recall, delays=()):
    return {"threshold": q, "false_warnings": false, "hours": hours, "events": events, "recall_before_onset": recall,
            "recall_at_5s": recall / 2, "recall_at_10s": 0.0, "reaction_delays_s": list(delays),
            "timed_events": len(delays)}


def _report(airport, points):
    return {"info": {"airport": airport}, "operating_curves": {INCURSION: {"descent": points}}}


def test_compliant_false_warnings_and_injected_recall_pool_per_threshold() -> None:
    compliant = [_report("KMDW", [_point(0.5, 3, 5.0, 0, 0.0), _point(0.9, 1, 5.0, 0, 0.0)]),
                 _report("KMDW", [_point(0.5, 5, 5.0, 0, 0.0), _point(0.9, 0, 5.0, 0, 0.0)])]
    injected = [_report("KMDW", [_point(0.5, 40, 4.0, 10, 0.9, (1, 2, 3)), _point(0.9, 9, 4.0, 10, 0.6, (4,))]),
                _report("KMDW", [_point(0.5, 10, 2.0, 30, 0.5, (5,)), _point(0.9, 2, 2.0, 30, 0.2, (6, 7))])]
    curves = combine(compliant, injected, INCURSION)
    low, high = curves["descent"]
    assert (low["threshold"], low["false_warnings"], low["hours"]) == (0.5, 8, 10.0)
    assert low["false_warnings_per_hour"] == pytest.approx(0.8)  # the injected roots' false alerts do not count
    assert low["caught_before_onset"] == 9 + 15 and low["recall_before_onset"] == pytest.approx(24 / 40)
    assert low["median_reaction_delay_s"] == 2.5 and low["timed_events"] == 4
    assert high["false_warnings_per_hour"] == pytest.approx(0.1) and high["recall_before_onset"] == pytest.approx(12 / 40)
    assert low["recall_lo"] < 0.6 < low["recall_hi"]
    assert choose(curves, 1.0)["descent"]["threshold"] == 0.5  # the higher recall within the budget
    assert choose(curves, 0.5)["descent"]["threshold"] == 0.9
    assert choose(curves, 0.05)["descent"] is None
    same_recall = {"descent": [{**_point(q, 0, 1.0, 10, 0.5), "false_warnings_per_hour": rate, "median_reaction_delay_s": d}
                               for q, rate, d in ((0.5, 0.9, 3.0), (0.8, 0.5, 3.0), (0.95, 0.2, 5.0), (1.0, 0.1, 8.0))]}
    assert choose(same_recall, 1.0)["descent"]["threshold"] == 0.8  # the shortest delay, then fewer false warnings


def test_reports_of_two_airports_or_no_report_are_refused(tmp_path: Path) -> None:
    with pytest.raises(DescentInputError, match="several airports"):
        combine([_report("KMDW", [_point(0.5, 1, 1.0, 0, 0.0)])], [_report("KSFO", [_point(0.5, 1, 1.0, 1, 1.0)])],
                INCURSION)
    with pytest.raises(DescentInputError, match="no alerts_eval.json") as err:
        load_report(tmp_path)
    assert str(tmp_path / "alerts_eval.json") in str(err.value)
    (tmp_path / "alerts_eval.json").write_text(json.dumps({"info": {}}))
    with pytest.raises(DescentInputError, match="operating_curves"):
        load_report(tmp_path)


def test_each_predictor_pools_over_the_reports_that_hold_it(tmp_path: Path) -> None:
    """A DESCENT replay and a baselines-only replay of the same roots: DESCENT from the first, the baseline from the
    second only (``DIR:NAME``), not twice."""
    both = {"info": {"airport": "KMDW"}, "operating_curves": {INCURSION: {
        "descent": [_point(0.5, 4, 10.0, 0, 0.0)], "state logic": [_point(None, 9, 10.0, 0, 0.0)]}}}
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "alerts_eval.json").write_text(json.dumps(both))
    assert parse_source(str(tmp_path / "a") + ":descent") == (tmp_path / "a", ["descent"])
    assert parse_source(str(tmp_path / "a")) == (tmp_path / "a", None)
    model = load_report(*parse_source(str(tmp_path / "a") + ":descent"))
    rules = _report("KMDW", [])
    rules["operating_curves"][INCURSION] = {"state logic": [_point(None, 1, 10.0, 0, 0.0)]}
    injected = [_report("KMDW", [_point(0.5, 0, 2.0, 10, 0.5)])]
    injected[0]["operating_curves"][INCURSION]["state logic"] = [_point(None, 0, 2.0, 10, 0.7)]
    curves = combine([model, rules], injected, INCURSION)
    assert curves["descent"][0]["false_warnings"] == 4 and curves["state logic"][0]["false_warnings"] == 1
    with pytest.raises(DescentInputError, match="no predictor 'cv'"):
        load_report(tmp_path / "a", ["cv"])

"""Per-incursion scores (live/alert_scores.py): warned before onset, reaction delay, and the split by what the
tracks show, on hand-made incursion records."""

from __future__ import annotations

import pytest

from descent_pyg.live.alert_scores import LOCK_ONLY, SHARED, timing_rows, wilson


def _record(source: str, warning: object, t: int = 1000, decided: int = 990) -> dict:
    return {"t": t, "decided_t": decided, "source": source, "warning": {"state logic": warning}}


def test_timing_splits_incursions_by_whether_the_tracks_show_them_on_the_runway_together() -> None:
    records = [_record("both", 4), _record("tracks", 12), _record("both", -3), _record("side_file", None),
               _record("side_file", 2)]
    row = timing_rows(records, ["state logic"])["state logic"]
    assert (row["events"], row["warned_before_onset"]) == (5, 3)
    assert row["reaction_delays_s"] == sorted([6, -2, 13, 8])  # first warning (t - warning) - decided
    assert row["median_reaction_delay_s"] == pytest.approx(7.0)
    shared, lock = row["by_source"][SHARED], row["by_source"][LOCK_ONLY]
    assert (shared["events"], shared["warned_before_onset"]) == (3, 2)
    assert (lock["events"], lock["warned_before_onset"]) == (2, 1)
    assert (shared["share_lo"], shared["share_hi"]) == pytest.approx(wilson(2, 3))
    empty = timing_rows([_record("both", 5)], ["state logic"])["state logic"]["by_source"][LOCK_ONLY]
    assert empty["events"] == 0 and empty["share_warned"] is None and empty["median_warning_s"] is None


def test_reaction_delay_after_sight_counts_from_the_later_of_decision_and_both_agents_in_the_feed() -> None:
    """An arrival still outside the fence at the decision: the delay after sight counts from its first report (plus
    the minimum history), and a record that was never seen counts in no delay after sight."""
    records = [{**_record("both", 4), "seen_t": 990},  # seen at the decision: 6 s either way
               {**_record("both", 2), "seen_t": 995},  # first warning 998: 8 s after the decision, 3 s after sight
               {**_record("both", 1), "seen_t": None}]
    row = timing_rows(records, ["state logic"])["state logic"]
    assert row["reaction_delays_s"] == [6, 8, 9]
    assert row["reaction_delays_seen_s"] == [3, 6] and row["median_reaction_delay_seen_s"] == pytest.approx(4.5)
    assert timing_rows([_record("both", 4)], ["state logic"])["state logic"]["reaction_delays_seen_s"] == []

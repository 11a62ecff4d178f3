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

"""``descent simulate --inject-errors``: default output byte-identical, events in a side file, the missed hold-short kind."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path
from typing import Sequence

import pytest

from descent_pyg.core.errors import DescentInputError
from descent_pyg.data.amelia_csv import read_track_file
from descent_pyg.sim.errors import HELD_THEN_ENTERED, INCURSION_CAUSES, MISSED_HOLD, ErrorParams, read_events
from descent_pyg.sim.simulate import simulate

# The reference outputs below depend on the CPU kind (most likely numpy's SIMD code paths, which differ in the last
# bits; the simulation diverges from there). Each set holds the output of the same old code on each machine kind it
# was recorded on: the earlier machines (the first) and an AVX2-only AMD EPYC (x86-64-v3; recorded 2026-12-20 by
# running git 8ca2ec4 and cd40bf5 there). A change to the simulator changes all of them.
# sha256 of KMDW_1_1672574400.csv from `simulate(["KMDW"], 1, 1, "2023-01-01", 3, root)` written by the simulator
# before the error option existed (git 8ca2ec4): with the option off, the output must not change.
# Re-recorded (first machine kind only) when a queue behind a held agent stopped breaking through it
# (sim/engine.py: only a follow deadlock breaks car-following); the AVX2-only kind's value is still to record.
DEFAULT_SHA256 = {"9eea7c7443ab44956122625614a32748a597929483c532d9fe935fbf136e256b"}
# sha256 of the CSV and of the side file of `simulate(["KMDW"], 1, 1, "2023-01-01", 3, root, errors=ErrorParams(0.3, 0.3))`
# written before the missed hold-short kind existed (git cd40bf5); the side file then had no "cause" field (its
# hash was the same on both machine kinds).
INJECTED_SHA256 = {"9a06a62d052948409027e9f59a36ea694345ffd9a2b3ca02757295e037f66dd1"}  # re-recorded as above
INJECTED_EVENTS_SHA256 = "d6511c719a6f9ccc9c3b703241b2c81d37489f46d2d48bcde1355e213ae38858"  # re-recorded as above
DAY_UNIX = 1672574400  # 2023-01-01 12:00 UTC, the default start hour


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_default_output_unchanged_and_zero_rate_identical(tmp_path: Path) -> None:
    off = simulate(["KMDW"], 1, 1, "2023-01-01", 3, tmp_path / "off")
    zero = simulate(["KMDW"], 1, 1, "2023-01-01", 3, tmp_path / "zero", errors=ErrorParams(0.0, 0.0))
    assert _sha(off.files["KMDW"][0]) in DEFAULT_SHA256
    assert _sha(zero.files["KMDW"][0]) == _sha(off.files["KMDW"][0])
    assert read_events(tmp_path / "off", "KMDW") is None and read_events(tmp_path / "zero", "KMDW") == []


def test_injected_errors_cli_writes_events(tmp_path: Path) -> None:
    root = tmp_path / "inj"
    res = subprocess.run([sys.executable, "-m", "descent_pyg.cli.main", "simulate", "--airport", "KMDW", "--hours", "1",
                          "--seed", "7", "--out", str(root), "--inject-errors", "0.3"], capture_output=True, text=True, timeout=240)
    assert res.returncode == 0, res.stderr[-1500:]
    counts = json.loads(res.stdout)["counts"]["KMDW"]
    events = read_events(root, "KMDW")
    kinds = {e["kind"] for e in events}
    assert kinds == {"runway_incursion", "separation"} and counts["injected_incursions"] > 0
    assert {e["cause"] for e in events if e["kind"] == "runway_incursion"} <= set(INCURSION_CAUSES)
    assert counts["injected_missed_holds"] >= sum(e.get("cause") == MISSED_HOLD for e in events) > 0  # counts: warm-up too
    csv = sorted((root / "raw_trajectories" / "kmdw").glob("*.csv"))[0]
    tf = read_track_file(csv)
    start = tf.unix_start
    for ev in events:  # every event lies in the written hour and names agents of the file
        assert start <= ev["t"] < start + 3600 and ev["agents"][0] in set(tf.agent_ids.tolist())
    bad = subprocess.run([sys.executable, "-m", "descent_pyg.cli.main", "simulate", "--airport", "KMDW", "--out",
                          str(tmp_path / "x"), "--inject-errors", "2"], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "--inject-errors" in bad.stderr


def test_zero_missed_hold_rate_changes_nothing(tmp_path: Path) -> None:
    """``missed_hold_p=0`` draws nothing: the older kinds' tracks and events are those written before it existed."""
    res = simulate(["KMDW"], 1, 1, "2023-01-01", 3, tmp_path / "r", errors=ErrorParams(0.3, 0.3, missed_hold_p=0.0))
    assert _sha(res.files["KMDW"][0]) in INJECTED_SHA256
    events = read_events(tmp_path / "r", "KMDW")
    incursions = [e for e in events if e["kind"] == "runway_incursion"]
    assert incursions and all(e["cause"] == HELD_THEN_ENTERED for e in incursions)
    old = "".join(json.dumps({k: v for k, v in e.items() if k not in ("cause", "decided_t")}, sort_keys=True) + "\n" for e in events)
    assert hashlib.sha256(old.encode()).hexdigest() == INJECTED_EVENTS_SHA256
    assert res.counts["KMDW"]["injected_missed_holds"] == 0
    # each held entry was decided while the agent stood at its hold line, shortly before it entered
    assert all(0 <= e["t"] - e["decided_t"] <= 60 for e in incursions)
    held = res.counts["KMDW"]["injected_held_opportunities"]
    assert held >= res.counts["KMDW"]["injected_incursions"] and res.counts["KMDW"]["injected_missed_hold_opportunities"] == 0


def _owns(lock_events: Sequence[tuple], groups: set, t: int) -> bool:
    """Whether a track's lock events (``(t, "acquire" | "release", role, groups)``) hold one of ``groups`` at ``t``."""
    for g in groups:
        acq = [e[0] for e in lock_events if e[1] == "acquire" and g in e[3] and e[0] <= t]
        rel = [e[0] for e in lock_events if e[1] == "release" and g in e[3] and e[0] < t]
        if acq and (not rel or max(acq) > max(rel)):
            return True
    return False


def test_missed_hold_drives_on_onto_an_owned_runway(tmp_path: Path) -> None:
    res = simulate(["KMDW"], 1, 1, "2023-01-01", 3, tmp_path / "r", keep_truth=True, errors=ErrorParams(missed_hold_p=1.0))
    events = [e for e in read_events(tmp_path / "r", "KMDW") if e["kind"] == "runway_incursion"]
    assert events and all(e["cause"] == MISSED_HOLD for e in events)  # (a); incursion_p = 0: no held entries
    assert res.counts["KMDW"]["injected_missed_hold_opportunities"] >= res.counts["KMDW"]["injected_missed_holds"]
    truths = {tr.track_id: tr for tr in res.truth["KMDW"][0]}
    lock = {rw.name: rw.index for rw in res.worlds["KMDW"].runways}
    for ev in events:
        t = ev["t"] - DAY_UNIX
        me, other = truths[ev["agents"][0]], truths[ev["agents"][1]]
        before = me.speed[(me.t >= t - 10) & (me.t <= t)]
        assert len(before) == 11 and before.min() > 2.0, (ev, before)  # (b) it never stopped for the hold line
        # (d) decided when the hold line would first have slowed it (moving, within a braking distance of it)
        assert 0 < ev["t"] - ev["decided_t"] <= 30 and me.speed[me.t == ev["decided_t"] - DAY_UNIX][0] > 2.0, ev
        groups = {lock[name] for name in ev["runway"].split(",")}
        assert _owns(other.events, groups, t) and other.t[0] <= t <= other.t[-1], ev  # (c) the other owns the runway
        assert not _owns(me.events, groups, t), ev  # ... and the errant agent never took it


@pytest.mark.parametrize("name", ["incursion_p", "close_follow_p", "missed_hold_p"])
def test_error_rates_must_be_probabilities(name: str) -> None:
    with pytest.raises(DescentInputError) as err:
        ErrorParams(**{name: 1.5})
    assert err.value.field == name


@pytest.mark.parametrize("line, field", [("{not json", None), ("[1, 2]", None), ('{"t": "soon"}', "t"),
                                         ('{"t": 5, "decided_t": NaN}', "decided_t")])
def test_a_bad_side_file_line_is_named(tmp_path: Path, line: str, field: str) -> None:
    path = tmp_path / "injected_events" / "kmdw.jsonl"
    path.parent.mkdir()
    path.write_text('{"kind": "separation", "t": 1, "agents": [1, 2]}\n\n' + line + "\n")
    with pytest.raises(DescentInputError) as err:
        read_events(tmp_path, "KMDW")
    assert err.value.row == 3 and err.value.field == field and "kmdw.jsonl" in str(err.value)

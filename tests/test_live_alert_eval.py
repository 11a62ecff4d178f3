"""``descent alerts-eval`` and ``descent bench live`` on real simulated data: truth, matching, the CLI."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from descent_pyg.core import keys as K
from descent_pyg.core.config import Config
from descent_pyg.data.amelia_csv import airport_limits, list_track_files, read_track_file
from descent_pyg.live.alert_eval import Replay, decision_leads, incursion_causes, metrics, warning_time
from descent_pyg.live.alerts import INCURSION, SEPARATION, Alert
from descent_pyg.live.config import LiveConfig
from descent_pyg.live.events import TrueEvent, merge_side_file, track_events, tracked_together_from
from descent_pyg.live.zones import RunwayZones
from descent_pyg.maps.airfield import load_airfield
from test_live_fixtures import TINY, live_ckpt, live_root  # noqa: F401

ENV = {**os.environ, "OMP_NUM_THREADS": "1"}


def _track(root: Path):
    return read_track_file(list_track_files(root, "KMDW")[0], airport_limits(root, "KMDW"))


def test_track_events_find_a_planted_separation(live_root: Path) -> None:  # noqa: F811
    tf = _track(live_root)
    zones = RunwayZones.from_airfield(load_airfield("KMDW", data_root=live_root))
    base = {(e.agents, e.t) for e in track_events(tf, zones, LiveConfig(), 10) if e.kind == SEPARATION}
    s0 = next(s for s in range(0, 3000, 30) if ((tf.present[:, s:s + 60].all(1) & (tf.values[:, s:s + 60, K.SEQ_SPEED] > 5)
                                                 .all(1)).any() and tf.present[:, s:s + 60].all(1).sum() >= 2))
    there = tf.present[:, s0:s0 + 60].all(1)
    i = np.flatnonzero(there & (tf.values[:, s0:s0 + 60, K.SEQ_SPEED] > 5).all(1))[0]
    j = np.flatnonzero(there & (np.arange(tf.num_agents) != i))[0]
    a, b = s0 + 30, s0 + 40
    tf.values[j, a:b, [K.SEQ_X, K.SEQ_Y]] = tf.values[i, a:b, [K.SEQ_X, K.SEQ_Y]] + 0.005  # 7 m apart
    found = [e for e in track_events(tf, zones, LiveConfig(), 10) if e.kind == SEPARATION and (e.agents, e.t) not in base]
    pair = tuple(sorted((int(tf.agent_ids[i]), int(tf.agent_ids[j]))))
    assert [(e.agents, e.t - tf.unix_start) for e in found] == [(pair, a)] and found[0].warnable


def test_a_pair_is_tracked_together_from_its_first_run_of_seconds_in_the_file(live_root: Path) -> None:  # noqa: F811
    """``tracked_together_from``: the second after both agents' first ``need`` seconds together in a real simulated
    file; ``None`` for an agent that the file does not hold."""
    tf = _track(live_root)
    i, j = 0, int(np.flatnonzero((tf.present[0][None] & tf.present).any(1) & (np.arange(tf.num_agents) != 0))[0])
    pair = (int(tf.agent_ids[i]), int(tf.agent_ids[j]))
    both = tf.present[i] & tf.present[j]
    k = next(k for k in range(len(both)) if both[k:k + 3].all())
    assert tracked_together_from(tf, pair, 3) == int(tf.unix_start + tf.frames[k + 3])
    assert tracked_together_from(tf, (pair[0], -1), 3) is None


def test_side_file_events_merge_or_are_added() -> None:
    ev = [TrueEvent(INCURSION, (1, 2), "04R/22L", 100, np.zeros(2))]
    side = [{"kind": INCURSION, "agents": [2, 1], "t": 104, "x_m": 0, "y_m": 0},
            {"kind": SEPARATION, "agents": [3, 4], "t": 150, "x_m": 5, "y_m": 6},
            {"kind": SEPARATION, "agents": [5, 6], "t": 999, "x_m": 5, "y_m": 6}]
    out = merge_side_file(ev, side, (0, 500))
    assert [(e.kind, e.agents, e.source) for e in out] == [(INCURSION, (1, 2), "both"), (SEPARATION, (3, 4), "side_file")]


def _alert(aid: int, kind: str, agents: tuple, ticks: range) -> Alert:
    a = Alert(aid, kind, agents, "", ticks[0], ticks[-1], 0.5, ticks[-1] + 5, np.zeros(2), ticks[0] + 5, 0.5)
    a.history = [(t, t + 5, 0.5, "caution") for t in ticks]
    return a


def test_matching_recall_precision_and_false_alerts() -> None:
    events = [TrueEvent(INCURSION, (1, 2), "r", 1000, np.zeros(2)), TrueEvent(INCURSION, (3, 4), "r", 2000, np.zeros(2))]
    early = _alert(1, INCURSION, (1, 2), range(975, 1001))  # 25 s before the first event
    false = _alert(2, INCURSION, (5, 6), range(1500, 1510))
    wrong_kind = _alert(3, SEPARATION, (3, 4), range(1990, 2001))
    assert warning_time(early, events[0], 50) == 25 and warning_time(early, events[1], 50) is None
    rep = Replay(Path("x"), None, events, {"m": [early, false, wrong_kind]}, {"m": {}}, 7200)
    inc = metrics([rep], 50)["m"][INCURSION]
    assert inc["recall_at_10s"] == inc["recall_at_20s"] == 0.5 and inc["recall_at_30s"] == 0.0
    assert inc["precision"] == 0.5 and inc["false_alerts_per_hour"] == 0.5 and inc["median_warning_s"] == 25
    assert metrics([rep], 50)["m"][SEPARATION]["false_alerts_per_hour"] == 0.5


def test_incursion_recall_split_by_side_file_cause() -> None:
    side = [{"kind": INCURSION, "agents": [2, 1], "t": 1003, "cause": "missed_hold"},
            {"kind": INCURSION, "agents": [3, 4], "t": 2000, "cause": "held_then_entered"}]
    tracks = [TrueEvent(INCURSION, (1, 2), "r", 1000, np.zeros(2)), TrueEvent(INCURSION, (5, 6), "r", 3000, np.zeros(2))]
    events = merge_side_file(tracks, side, (0, 5000))
    assert [(e.agents, e.source, e.cause) for e in events] == [((1, 2), "both", "missed_hold"),
                                                              ((3, 4), "side_file", "held_then_entered"), ((5, 6), "tracks", "")]
    alerts = [_alert(1, INCURSION, (1, 2), range(975, 1001)), _alert(2, INCURSION, (5, 6), range(2990, 3001))]
    by_cause = incursion_causes([Replay(Path("x"), None, events, {"m": alerts}, {"m": {}}, 3600)], 50)["m"]
    assert set(by_cause) == {"missed_hold", "held_then_entered", "none"}
    assert by_cause["missed_hold"]["recall_at_20s"] == 1.0 and by_cause["missed_hold"]["median_warning_s"] == 25
    assert by_cause["held_then_entered"]["caught"] == 0 and by_cause["none"]["recall_at_10s"] == 1.0
    assert decision_leads([Replay(Path("x"), None, events, {"m": alerts}, {"m": {}}, 3600)]) == {}  # no decided_t
    plain = [TrueEvent(INCURSION, (1, 2), "r", 1000, np.zeros(2))]  # no side file: no split
    assert incursion_causes([Replay(Path("x"), None, plain, {"m": alerts}, {"m": {}}, 3600)], 50) == {}


def test_decision_leads_bound_the_warning_of_a_causal_predictor() -> None:
    side = [{"kind": INCURSION, "agents": [2, 1], "t": 1003, "cause": "missed_hold", "decided_t": 995},
            {"kind": INCURSION, "agents": [3, 4], "t": 2000, "cause": "held_then_entered", "decided_t": 1975},
            {"kind": INCURSION, "agents": [7, 8], "t": 2500, "cause": "held_then_entered", "decided_t": 2496}]
    tracks = [TrueEvent(INCURSION, (1, 2), "r", 1000, np.zeros(2)), TrueEvent(INCURSION, (5, 6), "r", 3000, np.zeros(2))]
    events = merge_side_file(tracks, side, (0, 5000))
    assert [e.decided_t for e in events] == [995, 1975, 2496, None]  # a merged track event takes the side file's
    events[2].warnable = False  # not scored: left out of the bound too
    leads = decision_leads([Replay(Path("x"), None, events, {}, {}, 3600)])
    assert set(leads) == {"missed_hold", "held_then_entered", "all"}
    assert leads["missed_hold"] == {"events": 1, "share_decided_10s_ahead": 0.0, "share_decided_20s_ahead": 0.0,
                                    "share_decided_30s_ahead": 0.0, "median_decision_lead_s": 5.0}  # 1000 - 995
    assert leads["held_then_entered"]["share_decided_20s_ahead"] == 1.0 and leads["all"]["events"] == 2
    assert leads["all"]["share_decided_10s_ahead"] == 0.5 and leads["all"]["median_decision_lead_s"] == 15.0


def test_alerts_eval_cli(tmp_path: Path, live_root: Path, live_ckpt: Path) -> None:  # noqa: F811
    out = tmp_path / "eval"
    cmd = [sys.executable, "-m", "descent_pyg.cli.main", "alerts-eval", "--checkpoint", str(live_ckpt), "--airport",
           "KMDW", "--data-root", str(live_root), "--out-dir", str(out), "--max-seconds", "40", "--batch-ticks", "8", "--operating-points", "0.9:3"]
    res = subprocess.run(cmd, capture_output=True, text=True, env=ENV, timeout=240)
    assert res.returncode == 0, res.stderr[-2000:]
    rep = json.loads((out / "alerts_eval.json").read_text())
    assert set(rep["metrics"]) == {"descent", "constant_velocity", "recorded future", "state logic", "state logic + descent"}
    assert set(rep["metrics_warning"]) == set(rep["metrics"])
    separations = {name: sorted((a["agents"], a["first_t"]) for a in rep["alerts"]
                                if a["predictor"] == name and a["kind"] == SEPARATION)
                   for name in ("descent", "state logic + descent")}
    assert separations["descent"] == separations["state logic + descent"]  # separation stays on DESCENT's modes
    assert set(rep["operating_points"]) == {"p>=0.9, 3 tick(s)"}
    assert set(rep["operating_points"]["p>=0.9, 3 tick(s)"]) == {"descent", "constant_velocity", "recorded future"}
    assert rep["info"]["hours"] == pytest.approx(40 / 3600)
    assert all(e["t"] < 1672574400 + 40 for e in rep["events"])
    assert rep["metrics"]["descent"]
    for name, kinds in rep["metrics"].items():  # the episode records add up to the tables
        for kind, row in kinds.items():
            mine = [a for a in rep["alerts"] if a["predictor"] == name and a["kind"] == kind]
            assert len(mine) == row["alerts"] and sum(not a["matched"]["caution"] for a in mine) == row["false_alerts"]
            warned = [a for a in mine if a["first_warning_t"] is not None]
            assert len(warned) == rep["metrics_warning"][name][kind]["alerts"]
            caught = [e for e in rep["events"] if e["kind"] == kind and e["warnable"] and e["warning_s"]["caution"][name] is not None]
            assert len(caught) == row["caught"]
    for row in rep["metrics"]["descent"].values():
        assert {"recall_at_10s", "recall_at_20s", "recall_at_30s", "precision", "median_warning_s",
                "false_alerts_per_hour"} <= set(row)
    md = (out / "alerts_eval.md").read_text()
    assert "| runway_incursion | descent |" in md and "| recorded future (reference) |" in md
    assert "| separation | p>=0.9, 3 tick(s) | descent |" in md
    bad = subprocess.run(cmd[:-1] + ["0.9"], capture_output=True, text=True, env=ENV, timeout=240)
    assert bad.returncode != 0 and "PROBABILITY:TICKS" in bad.stderr
    assert (out / "alerts_timeline.png").stat().st_size > 1000
    assert all((out / f"alerts_curve_{kind}.png").stat().st_size > 1000 for kind in (INCURSION, SEPARATION))
    assert len(rep["operating_curves"][INCURSION]["descent"]) > 1 and len(rep["operating_curves"][INCURSION]["state logic"]) == 1
    assert len(rep["operating_curves"][INCURSION]["state logic + descent"]) > 1  # staged by DESCENT's probability
    assert "Warnings (the stage an operator hears" in md
    assert rep["operating_curves"][INCURSION]["descent"][0]["hours"] == pytest.approx(40 / 3600)
    curves = subprocess.run([sys.executable, "-m", "descent_pyg.cli.main", "alerts-curves", "--compliant", str(out),
                             "--injected", str(out / "alerts_eval.json"), "--out-dir", str(tmp_path / "curves")],
                            capture_output=True, text=True, env=ENV, timeout=240)
    assert curves.returncode == 0, curves.stderr[-2000:]
    pooled = json.loads((tmp_path / "curves" / "operating_curves.json").read_text())
    assert pooled["airport"] == "KMDW" and set(pooled["chosen"]) == {INCURSION, SEPARATION}
    assert set(pooled["curves"][SEPARATION]) == set(rep["metrics"]) - {"state logic"}  # it raises no separations
    assert set(rep["metrics"]["state logic"]) == {INCURSION} and "| separation | state logic |" not in md
    assert rep["info"]["model_ticks"] == rep["info"]["ticks"] > 0
    assert [p["false_warnings"] for p in pooled["curves"][SEPARATION]["descent"]] == \
        [p["false_warnings"] for p in rep["operating_curves"][SEPARATION]["descent"]]
    assert (tmp_path / "curves" / f"curve_{SEPARATION}.png").stat().st_size > 1000
    lazy = tmp_path / "lazy"
    res = subprocess.run(cmd[:cmd.index("--out-dir")] + ["--out-dir", str(lazy), "--max-seconds", "40",
                                                         "--model-on-cautions", "--no-figures"],
                         capture_output=True, text=True, env=ENV, timeout=240)
    assert res.returncode == 0, res.stderr[-2000:]
    cautious = json.loads((lazy / "alerts_eval.json").read_text())
    assert set(cautious["metrics"]) == set(rep["metrics"]) - {"descent"}
    assert set(cautious["metrics"]["state logic + descent"]) == {INCURSION}  # DESCENT's separations: not replayed
    assert cautious["metrics"]["state logic + descent"] == {INCURSION: rep["metrics"]["state logic + descent"][INCURSION]}
    assert cautious["info"]["model_ticks"] < cautious["info"]["ticks"] == rep["info"]["ticks"]


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_alerts_eval_stops_on_sigterm_without_writing(tmp_path: Path, live_root: Path, live_ckpt: Path,  # noqa: F811
                                                      jobs: str) -> None:
    out = tmp_path / "eval"
    cmd = [sys.executable, "-m", "descent_pyg.cli.main", "alerts-eval", "--checkpoint", str(live_ckpt), "--airport",
           "KMDW", "--data-root", str(live_root), "--out-dir", str(out), "--no-figures", "--jobs", jobs]
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True, env=ENV)
    try:
        seen, loaded = [], 0
        for line in proc.stderr:  # a runtime is loaded once its log line is out (the parent's, then the worker's)
            seen.append(line)
            loaded += "live KMDW: checkpoint" in line
            if loaded == int(jobs):
                break
        kids = [int(k) for k in subprocess.run(["pgrep", "-P", str(proc.pid)], capture_output=True, text=True,
                                               timeout=30).stdout.split()]
        assert len(kids) >= int(jobs) - 1, kids  # the worker (and the pool's helper processes) are running
        proc.send_signal(signal.SIGTERM)
        rest = proc.communicate(timeout=120)[1]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=30)
    assert proc.returncode == 130, "".join(seen)[-2000:] + rest[-2000:]
    assert "stopped by a signal" in rest and not (out / "alerts_eval.json").exists()
    deadline = time.monotonic() + 30
    while [k for k in kids if _alive(k)] and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not [k for k in kids if _alive(k)]  # the worker was terminated with its parent, not left replaying


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0] != "Z"  # a zombie has ended


def test_bench_live_pools_agents_to_the_requested_count(live_root: Path) -> None:  # noqa: F811
    from descent_pyg.live.bench import bench_live, untrained

    cfg = Config.from_dict({**TINY, "data": {**TINY["data"], "data_root": str(live_root)}})
    res = bench_live([3, 12], {"tiny": untrained(cfg)}, live_root, "KMDW", repeats=1, window_s=240)
    rows = {r["requested"]: r for r in res["rows"]}
    assert rows[3]["agents"] == 3 and rows[3]["seconds_pooled"] == 1
    assert rows[12]["agents"] == 12 and rows[12]["seconds_pooled"] >= 2 > 0 < rows[12]["tick_p95_s"]
    assert res["busiest_second_agents"] < 12


def _tick_from_track(tf, col: int):
    """The agents recorded at column ``col`` as a tick (positions and speeds from the track; modes empty)."""
    from descent_pyg.live.predict import TickPrediction

    rows = np.flatnonzero(tf.present[:, col] & tf.present[:, col - 1])
    xy = tf.values[..., [K.SEQ_X, K.SEQ_Y]] * 1000.0
    return TickPrediction(int(tf.unix_start + tf.frames[col]), tf.agent_ids[rows].astype(np.int64),
                          tf.agent_type[rows].astype(np.int64), xy[rows, col], np.zeros((len(rows), 1, 1, 2)),
                          np.ones((len(rows), 1)), np.zeros(len(rows)), tf.values[rows, col, K.SEQ_SPEED] * K.KNOTS_TO_MPS,
                          xy[rows, col - 1])


def test_recorded_future_warns_of_a_planted_separation_at_the_lead_cap(live_root: Path) -> None:  # noqa: F811
    """The reference predictor on a real simulated track: the recorded future is the modes, and a separation
    planted 40 s ahead is warned of as soon as it lies within ``max_lead_s`` and is confirmed."""
    from descent_pyg.core.airports import get_airport
    from descent_pyg.live.alert_eval import ABSENT_M, Replay, match, recorded_future
    from descent_pyg.live.alerts import AlertEngine, AlertTracker

    tf = _track(live_root)
    s0 = next(s for s in range(1, 3000, 30) if ((tf.present[:, s:s + 60].all(1) & (tf.values[:, s:s + 60, K.SEQ_SPEED] > 5)
                                                 .all(1)).any() and tf.present[:, s:s + 60].all(1).sum() >= 2))
    there = tf.present[:, s0:s0 + 60].all(1)
    i = np.flatnonzero(there & (tf.values[:, s0:s0 + 60, K.SEQ_SPEED] > 5).all(1))[0]
    j = np.flatnonzero(there & (np.arange(tf.num_agents) != i))[0]
    tf.values[j, s0 + 40:s0 + 50, [K.SEQ_X, K.SEQ_Y]] = tf.values[i, s0 + 40:s0 + 50, [K.SEQ_X, K.SEQ_Y]] + 0.005
    tick = recorded_future(tf, _tick_from_track(tf, s0 + 10), 50)
    row = int(np.flatnonzero(tick.agent_ids == tf.agent_ids[i])[0])
    np.testing.assert_allclose(tick.modes[row, 0, :10], tf.values[i, s0 + 11:s0 + 21, [K.SEQ_X, K.SEQ_Y]].T * 1000.0)
    gone = ~tf.present[:, s0 + 11:s0 + 61]  # [N, 50] seconds an agent is not recorded: far away
    far = np.abs(tick.modes[:, 0, :, 0]) >= ABSENT_M
    rows = [int(np.flatnonzero(tf.agent_ids == a)[0]) for a in tick.agent_ids]
    assert (far == gone[rows]).all()

    zones = RunwayZones.from_airfield(load_airfield("KMDW", data_root=live_root))
    cfg = LiveConfig()
    eng = AlertEngine(zones, AlertTracker(get_airport("KMDW").frame, cfg), cfg)
    for col in range(s0, s0 + 50):
        eng(recorded_future(tf, _tick_from_track(tf, col), 50))
    eng.finish()
    events = [e for e in track_events(tf, zones, cfg, 10) if s0 <= e.t - tf.unix_start < s0 + 50]
    pair = tuple(sorted((int(tf.agent_ids[i]), int(tf.agent_ids[j]))))
    planted = [e for e in events if e.kind == SEPARATION and e.agents == pair]
    assert len(planted) == 1
    rep = Replay(Path("x"), tf, events, {"ref": eng.tracker.all()}, {"ref": {}}, 50)
    (m,) = [m for m in match(rep, 50)["matches"] if m.event is planted[0]]
    # the conflict is 40 s ahead at the first tick: the alert opens once it is within 35 s and confirmed
    assert m.warning["ref"] == int(cfg.max_lead_s) - (cfg.confirm_ticks - 1)


def test_recorded_future_keeps_time_across_seconds_without_a_row(live_root: Path) -> None:  # noqa: F811
    """A file's frames skip the seconds where no agent has a row; the recorded future of a tick after such a gap
    is still the positions of the next seconds, not of the columns that follow."""
    import dataclasses as dc

    from descent_pyg.live.alert_eval import recorded_future

    full = _track(live_root)
    s0 = next(s for s in range(20, 3000, 7) if (full.present[:, s:s + 20].all(1)).sum() >= 1)
    keep = np.ones(len(full.frames), dtype=bool)
    keep[s0 + 3:s0 + 5] = False  # two seconds without a row
    gap = dc.replace(full, frames=full.frames[keep], present=full.present[:, keep], org=full.org[:, keep],
                     aircraft_row=full.aircraft_row[:, keep], values=full.values[:, keep])
    col = s0 + 1  # a tick before the gap, in the gapped file's columns too
    tick = recorded_future(gap, _tick_from_track(full, col), 10)
    i = int(np.flatnonzero(full.present[:, s0:s0 + 20].all(1))[0])
    row = int(np.flatnonzero(tick.agent_ids == full.agent_ids[i])[0])
    truth = full.values[i, col + 1:col + 11][:, [K.SEQ_X, K.SEQ_Y]] * 1000.0  # [10, 2] seconds col+1 .. col+10
    future = tick.modes[row, 0]
    np.testing.assert_allclose(future[[0, 3, 4, 9]], truth[[0, 3, 4, 9]])  # around the gap: the same seconds
    assert (np.abs(future[[1, 2]]) >= 1.0e6).all()  # seconds s0 + 3, s0 + 4 without a row: absent

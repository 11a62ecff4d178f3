"""``descent simulate --inject-errors``: zero rates write the default output, events in a side file that match the
tracks and the counts, the missed hold-short kind."""

from __future__ import annotations

import csv
import hashlib
import json
import subprocess
import sys
from pathlib import Path
from collections import Counter
from types import SimpleNamespace
from typing import Dict, Sequence

import numpy as np
import pytest
from scipy.spatial import cKDTree

from descent_pyg.core import keys as K
from descent_pyg.core.errors import DescentInputError
from descent_pyg.data.amelia_csv import read_track_file
from descent_pyg.maps.airfield import load_airfield
from descent_pyg.sim.errors import (HELD_THEN_ENTERED, INCURSION_CAUSES, IN_THE_WAY_M, MISSED_HOLD, ErrorParams, in_the_way,
                                    read_events)
from descent_pyg.sim.kinematics import densify, make_path
from descent_pyg.sim.simulate import simulate

DAY_UNIX = 1672574400  # 2023-01-01 12:00 UTC, the default start hour


DEMAND = ("arrival_demand", "departure_demand", "vehicle_demand")


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _rows_at(csv_path: Path, t: int) -> Dict[int, int]:
    """``{agent id: rows}`` of the CSV's Frame ``t`` (seconds after the file's start)."""
    with open(csv_path, newline="") as fh:
        rows = [r for r in csv.DictReader(fh) if int(r["Frame"]) == t]
    return Counter(int(r["ID"]) for r in rows)


def test_zero_error_rates_write_the_default_output(tmp_path: Path) -> None:
    """Error rates of 0 draw nothing: the tracks are byte-identical to a run without the option (same machine, same
    seed), and the side file is empty where the option-less run writes none."""
    off = simulate(["KMDW"], 1, 1, "2023-01-01", 3, tmp_path / "off")
    zero = simulate(["KMDW"], 1, 1, "2023-01-01", 3, tmp_path / "zero", errors=ErrorParams(0.0, 0.0))
    assert off.files["KMDW"][0].stat().st_size > 100_000
    assert _sha(zero.files["KMDW"][0]) == _sha(off.files["KMDW"][0])
    assert read_events(tmp_path / "off", "KMDW") is None and read_events(tmp_path / "zero", "KMDW") == []
    assert {k: zero.counts["KMDW"][k] for k in DEMAND} == {k: off.counts["KMDW"][k] for k in DEMAND}


def test_injected_errors_cli_writes_events(tmp_path: Path) -> None:
    """``--inject-errors`` writes the side file, also with ``--keep-separation`` (whose aircraft park off the lanes)."""
    root = tmp_path / "inj"
    res = subprocess.run([sys.executable, "-m", "descent_pyg.cli.main", "simulate", "--airport", "KMDW", "--hours", "1",
                          "--seed", "7", "--out", str(root), "--inject-errors", "0.3", "--keep-separation"],
                         capture_output=True, text=True, timeout=240)
    assert res.returncode == 0, res.stderr[-1500:]
    counts = json.loads(res.stdout)["counts"]["KMDW"]
    events = read_events(root, "KMDW")
    kinds = {e["kind"] for e in events}
    assert kinds == {"runway_incursion", "separation"} and counts["injected_incursions"] > 0
    assert {e["cause"] for e in events if e["kind"] == "runway_incursion"} <= set(INCURSION_CAUSES)
    assert counts["injected_missed_holds"] >= sum(e.get("cause") == MISSED_HOLD for e in events)  # counts: warm-up too
    csv = sorted((root / "raw_trajectories" / "kmdw").glob("*.csv"))[0]
    tf = read_track_file(csv)
    start = tf.unix_start
    for ev in events:  # every event lies in the written hour and names agents of the file
        assert start <= ev["t"] < start + 3600 and ev["agents"][0] in set(tf.agent_ids.tolist())
    af = load_airfield("KMDW")
    lanes = cKDTree(np.concatenate([densify(af.node_xy[[u, v]], 1.0) for u, v in af.graph.edges()]))
    standing = tf.present & (tf.values[..., K.SEQ_SPEED] == 0.0)
    off_lane = lanes.query(tf.values[standing][:, [K.SEQ_X, K.SEQ_Y]] * 1000.0)[0]
    assert (off_lane > 40.0).sum() > 100  # aircraft parked beside their stands' nodes
    bad = subprocess.run([sys.executable, "-m", "descent_pyg.cli.main", "simulate", "--airport", "KMDW", "--out",
                          str(tmp_path / "x"), "--inject-errors", "2"], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "--inject-errors" in bad.stderr


def test_zero_missed_hold_rate_draws_no_missed_holds(tmp_path: Path) -> None:
    """``missed_hold_p=0``: the same traffic demand as without errors, only held-then-entered incursions, and one
    event in the side file per counted injection, each at a second where both its agents are in the CSV."""
    off = simulate(["KMDW"], 1, 1, "2023-01-01", 3, tmp_path / "off")
    res = simulate(["KMDW"], 1, 1, "2023-01-01", 3, tmp_path / "r", keep_truth=True,
                   errors=ErrorParams(0.3, 0.3, missed_hold_p=0.0))
    counts = res.counts["KMDW"]
    assert {k: counts[k] for k in DEMAND} == {k: off.counts["KMDW"][k] for k in DEMAND}
    events = read_events(tmp_path / "r", "KMDW")
    incursions = [e for e in events if e["kind"] == "runway_incursion"]
    assert incursions and all(e["cause"] == HELD_THEN_ENTERED for e in incursions)
    assert len(incursions) == counts["injected_incursions"]
    assert sum(e["kind"] == "separation" for e in events) == counts["injected_separations"] > 0
    assert counts["injected_missed_holds"] == counts["injected_missed_hold_opportunities"] == 0
    # each held entry was decided while the agent stood at its hold line, shortly before it entered, and while a
    # take-off or landing that owned the runway was in its way
    assert all(0 <= e["t"] - e["decided_t"] <= 60 for e in incursions)
    truths = {tr.track_id: tr for tr in res.truth["KMDW"][0]}
    lock = {rw.name: rw.index for rw in res.worlds["KMDW"].runways}
    for e in incursions:
        groups = {lock[name] for name in e["runway"].split(",")}
        roles = _owning_roles(truths[e["agents"][1]].events, groups, e["decided_t"] - DAY_UNIX)
        assert roles & {"takeoff", "landing", "landing_cross"}, e
    assert counts["injected_held_opportunities"] >= counts["injected_incursions"]
    csv_path = res.files["KMDW"][0]
    for ev in events:
        rows = _rows_at(csv_path, ev["t"] - DAY_UNIX)
        assert all(rows.get(a) == 1 for a in ev["agents"]), (ev, dict(rows))


def _owning_roles(lock_events: Sequence[tuple], groups: set, t: int) -> set:
    """Roles of a track's lock events (``(t, "acquire" | "release", role, groups)``) holding one of ``groups`` at ``t``."""
    roles = set()
    for g in groups:
        acq = [e for e in lock_events if e[1] == "acquire" and g in e[3] and e[0] <= t]
        rel = [e[0] for e in lock_events if e[1] == "release" and g in e[3] and e[0] < t]
        if acq and (not rel or acq[-1][0] > max(rel)):
            roles.add(acq[-1][2])
    return roles


def _owns(lock_events: Sequence[tuple], groups: set, t: int) -> bool:
    """Whether a track's lock events hold one of ``groups`` at ``t``."""
    return bool(_owning_roles(lock_events, groups, t))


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
        # (e) decided in the way of a take-off or landing, named at entry where one is still in the way
        assert _owning_roles(other.events, groups, t) & {"takeoff", "landing", "landing_cross"}, ev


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


def _straight(a: Sequence[float], b: Sequence[float], v: float) -> object:
    """A finalised straight path from ``a`` to ``b`` capped at ``v`` m/s."""
    return make_path(np.array([a, b], dtype=float), v, 2.0, 2.0).finalize()


def _on(path: object, s: float, v: float, gates: Sequence[object] = ()) -> SimpleNamespace:
    return SimpleNamespace(plan=SimpleNamespace(path=path, gates=list(gates)), s=s, v=v)


def _user_gate(role: str, span: tuple) -> SimpleNamespace:
    return SimpleNamespace(role=role, held={0}, freed=set(), spans={0: span}, s_in=span[0], s_out=span[1])


@pytest.mark.parametrize("user_x, crossing_x, role, expected", [
    (-900.0, 1000.0, "landing", True),  # on final, the crossing ahead on its runway
    (1200.0, 1000.0, "landing", False),  # rolled past the crossing
    (960.0, 1000.0, "landing", False),  # passes it at 60 m/s before the crossing aircraft gets there
    (-900.0, 1000.0, "crossing", False),  # another taxiing crossing is never in the way
])
def test_an_injected_entry_needs_a_take_off_or_landing_in_its_way(user_x: float, crossing_x: float, role: str,
                                                                   expected: bool) -> None:
    """``in_the_way`` on runway 0 along x (its strip 30 m either side): a user on ``[0, 2000]`` m of it, an entrant
    taxiing at 8 m/s across it at ``crossing_x``, 70 m before the strip."""
    user_path = _straight((-1000.0, 0.0), (2000.0, 0.0), 60.0)
    user = _on(user_path, user_x + 1000.0, 60.0, [_user_gate(role, (1000.0, 3000.0))])
    entrant = _on(_straight((crossing_x, -200.0), (crossing_x, 200.0), 8.0), 100.0, 8.0)
    gate = SimpleNamespace(spans={0: (170.0, 230.0)}, s_in=170.0, s_out=230.0)
    assert in_the_way(entrant, gate, user, 0) is expected


@pytest.mark.parametrize("crossing_x, expected", [(40.0, True), (1000.0, False)])
def test_a_crossed_runway_is_in_the_way_only_near_the_intersection(crossing_x: float, expected: bool) -> None:
    """A landing on a runway along y crosses runway 0 (along x) at x = 0: an entrant crossing runway 0 within
    ``IN_THE_WAY_M`` of the intersection is in its way, one 1 km from it is not."""
    user_path = _straight((0.0, -2000.0), (0.0, 1000.0), 60.0)
    user = _on(user_path, 1000.0, 60.0, [_user_gate("landing", (1970.0, 2030.0))])  # its 60 m on runway 0's strip
    entrant = _on(_straight((crossing_x, -200.0), (crossing_x, 200.0), 8.0), 100.0, 8.0)
    gate = SimpleNamespace(spans={0: (170.0, 230.0)}, s_in=170.0, s_out=230.0)
    assert IN_THE_WAY_M < 1000.0 - 30.0
    assert in_the_way(entrant, gate, user, 0) is expected

"""Runway conflicts that end once one agent has left the other behind, alert stages, and the state logic."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from descent_pyg.core.airports import get_airport
from descent_pyg.live.alert_eval import Replay, metrics
from descent_pyg.live.alerts import CAUTION, INCURSION, WARNING, AlertTracker, Candidate, incursion_candidates
from descent_pyg.live.config import LiveConfig
from descent_pyg.live.events import TrueEvent
from descent_pyg.live.predict import TickPrediction
from descent_pyg.live.state_logic import CLIMBING_FTPS, StateLogicConfig, StateLogicEngine
from descent_pyg.live.zones import RunwayZones, apart_on_runway
from descent_pyg.maps.runway_holds import RunwayHolds

F = 50
ZONES = RunwayZones(["09/27"], np.array([[0.0, 0.0]]), np.array([[1.0, 0.0]]), np.array([[500.0, 2500.0]]))
FRAME = get_airport("KMDW").frame


def _roll_and_crossing(t: int, crossing_at: float) -> TickPrediction:
    """A take-off roll at 1000 m along the runway, 50 m/s towards higher arc positions, and an aircraft 100 m to
    the side at ``crossing_at`` that drives onto the runway at 5 m/s (one mode each)."""
    steps = np.arange(1, F + 1, dtype=float)
    roll = np.stack([1000.0 + 50.0 * steps, np.zeros(F)], -1)
    drive = np.stack([np.full(F, crossing_at), -100.0 + 5.0 * steps], -1)
    return TickPrediction(t, np.array([1, 2]), np.array([0, 0]), np.array([[1000.0, 0.0], [crossing_at, -100.0]]),
                          np.stack([roll, drive])[:, None], np.ones((2, 1)), np.zeros(2), np.array([50.0, 5.0]),
                          np.array([[950.0, 0.0], [crossing_at, -105.0]]))


def test_a_crossing_behind_a_roll_that_has_passed_is_no_conflict() -> None:
    ahead = incursion_candidates(_roll_and_crossing(0, 1800.0), ZONES, LiveConfig(), set())
    assert [(c.kind, c.agents) for c in ahead] == [(INCURSION, (1, 2))]
    assert incursion_candidates(_roll_and_crossing(0, 800.0), ZONES, LiveConfig(), set()) == []
    cfg = LiveConfig()
    # b 200 m ahead of a and running away; a standing (lined up behind), crossing, or rolling after it
    assert apart_on_runway(np.array(0.0), np.array(0.0), np.array(200.0), np.array(60.0), cfg)
    assert not apart_on_runway(np.array(0.0), np.array(0.0), np.array(200.0), np.array(-60.0), cfg)  # coming back
    assert not apart_on_runway(np.array(0.0), np.array(40.0), np.array(200.0), np.array(60.0), cfg)  # chasing it
    assert apart_on_runway(np.array(0.0), np.array(3.0), np.array(200.0), np.array(60.0), cfg)  # crossing at an angle
    assert not apart_on_runway(np.array(0.0), np.array(0.0), np.array(20.0), np.array(60.0), cfg)  # still alongside
    # a landing behind a departure: separated from 6,000 ft (1,829 m) down the runway unless it catches up
    assert apart_on_runway(np.array(0.0), np.array(70.0), np.array(3000.0), np.array(83.0), cfg)
    assert not apart_on_runway(np.array(0.0), np.array(70.0), np.array(1500.0), np.array(83.0), cfg)
    assert not apart_on_runway(np.array(0.0), np.array(70.0), np.array(3000.0), np.array(40.0), cfg)


def test_an_episode_escalates_from_caution_to_warning_once() -> None:
    records = []
    tr = AlertTracker(FRAME, dataclasses.replace(LiveConfig(), confirm_ticks=1), records.append, warning_probability=0.8)
    for t, p in enumerate([0.6, 0.9, 0.6]):
        tr.update(t, [Candidate(INCURSION, (1, 2), "r", p, 10, np.zeros(2))])
    (a,) = tr.open.values()
    assert (a.stage, a.first_warning_t) == (WARNING, 1) and [h[3] for h in a.history] == [CAUTION, WARNING, CAUTION]
    assert [(r["event"], r["stage"]) for r in records] == [("open", CAUTION), ("update", WARNING), ("update", WARNING)]
    tr.update(3, [Candidate(INCURSION, (3, 4), "r", 0.2, 10, np.zeros(2), stage=WARNING)])  # its own stage rules
    assert tr.open[(INCURSION, (3, 4), "r")].stage == WARNING


def test_warning_scores_count_only_warnings() -> None:
    tr = AlertTracker(FRAME, dataclasses.replace(LiveConfig(), confirm_ticks=1), warning_probability=0.8)
    for t in range(980, 1001):  # caution from 980, warning from 995, before the event at 1000
        tr.update(t, [Candidate(INCURSION, (1, 2), "r", 0.9 if t >= 995 else 0.6, 5, np.zeros(2))])
    for t in range(1500, 1505):  # a caution that never warns: false at the caution stage only
        tr.update(t, [Candidate(INCURSION, (5, 6), "r", 0.6, 5, np.zeros(2))])
    tr.close_all(1505)
    rep = Replay(Path("x"), None, [TrueEvent(INCURSION, (1, 2), "r", 1000, np.zeros(2))], {"m": tr.all()}, {"m": {}}, 3600)
    caution, warning = metrics([rep], 50)["m"][INCURSION], metrics([rep], 50, stage=WARNING)["m"][INCURSION]
    assert caution["median_warning_s"] == 20 and caution["false_alerts"] == 1 and caution["alerts"] == 2
    assert warning["median_warning_s"] == 5 and warning["false_alerts"] == 0 and warning["alerts"] == 1


def _approach(t: int, gap_m: float, speed: float, prev_speed: float) -> TickPrediction:
    """A roll at 1000 m (50 m/s) and an aircraft ``gap_m`` outside the strip at 1800 m closing on it at ``speed``."""
    y = -(30.0 + gap_m)
    return TickPrediction(t, np.array([1, 2]), np.array([0, 0]), np.array([[1000.0 + 50 * t, 0.0], [1800.0, y]]),
                          np.zeros((2, 1, F, 2)), np.ones((2, 1)), np.zeros(2), np.array([50.0, speed]),
                          np.array([[950.0 + 50 * t, 0.0], [1800.0, y - prev_speed]]))


def _state_logic() -> StateLogicEngine:
    cfg = dataclasses.replace(LiveConfig(), confirm_ticks=1)
    return StateLogicEngine(ZONES, AlertTracker(FRAME, cfg), cfg)


def test_state_logic_warns_a_missed_hold_short_and_not_one_braking_for_it() -> None:
    eng = _state_logic()
    stages = [[c.stage for c in eng.candidates(_approach(0, gap, 10.0, 10.0))] for gap in (80.0, 30.0, 15.0)]
    assert stages == [[], [CAUTION], [WARNING]]  # 10 m/s needs 0.6, 1.7, 3.3 m/s² to stop at the edge
    braking = [eng.candidates(_approach(0, gap, v, v + 1.0)) for gap, v in ((60.0, 10.0), (35.0, 8.0), (15.0, 5.0))]
    assert braking == [[], [], []]  # slowing for a hold line 10 m before the edge needs under 1.5 m/s²


def test_state_logic_raises_a_held_agent_that_goes() -> None:
    eng = _state_logic()
    assert eng.candidates(_approach(0, 20.0, 0.0, 0.0)) == []  # holding short: no alert
    assert [c.stage for c in eng.candidates(_approach(5, 19.0, 1.5, 1.0))] == [CAUTION]
    assert [c.stage for c in eng.candidates(_approach(8, 12.0, 2.0, 2.0))] == [WARNING]  # edge within 8 s


def _with_hold_line(hold_gap_m: float = 50.0) -> StateLogicEngine:
    """The state logic with one holding position at 1800 m along the runway, ``hold_gap_m`` outside the strip edge
    on the approaching aircraft's side (and one on the far side, which must not count)."""
    from descent_pyg.maps.runway_holds import RunwayHolds

    cfg = dataclasses.replace(LiveConfig(), confirm_ticks=1)
    points = np.array([[1800.0, -(30.0 + hold_gap_m)], [1800.0, 30.0 + hold_gap_m], [1800.0, -900.0]])
    holds = RunwayHolds.from_points(points, ZONES, cfg.runway_half_width_m, 150.0)
    assert holds.runway.tolist() == [0, 0] and holds.side.tolist() == [-1.0, 1.0]  # the far-away node protects none
    return StateLogicEngine(ZONES, AlertTracker(FRAME, cfg), cfg, holds=holds)


def test_state_logic_cautions_from_the_holding_position_before_the_strip_edge() -> None:
    # 10 m/s towards a hold line 50 m before the strip edge: stopping there needs 1.3, 1.7, 2.5 m/s² at 90, 80, 70 m
    # from the edge (40, 30, 20 m before the line), where the strip-edge rule needs only 0.6 to 0.7
    assert [c.stage for c in _state_logic().candidates(_approach(0, 70.0, 10.0, 10.0))] == []
    stages = [[c.stage for c in _with_hold_line().candidates(_approach(0, gap, 10.0, 10.0))] for gap in (90.0, 80.0, 70.0)]
    assert stages == [[], [CAUTION], [CAUTION]]
    braking = [_with_hold_line().candidates(_approach(0, gap, v, v + 1.0)) for gap, v in ((90.0, 8.0), (70.0, 6.0), (55.0, 2.0))]
    assert braking == [[], [], []]  # slowing for the line needs 1.0 and 1.2 m/s²; 5 m before it, no rule


def test_state_logic_warns_one_that_needed_braking_and_did_not_brake() -> None:
    # 10 m/s, 23 m from the strip edge: stopping there needs 2.2 m/s² now (caution) and needed 1.5 a second ago
    kept = _state_logic()
    kept.candidates(_approach(0, 33.0, 10.0, 10.0))
    assert [c.stage for c in kept.candidates(_approach(1, 23.0, 10.0, 10.0))] == [WARNING]
    braked = _state_logic()  # the same place and speed, after slowing from 11 m/s: caution only
    braked.candidates(_approach(0, 34.0, 11.0, 11.0))
    assert [c.stage for c in braked.candidates(_approach(1, 23.0, 10.0, 10.0))] == [CAUTION]


def test_state_logic_warns_when_an_agent_held_at_its_holding_position_goes() -> None:
    eng = _with_hold_line()
    assert eng.candidates(_approach(0, 50.0, 0.0, 0.0)) == []  # waiting at its hold line while the runway is in use
    assert [c.stage for c in eng.candidates(_approach(3, 48.8, 1.2, 1.2))] == [CAUTION]  # moving off: 1.2 m so far
    assert [c.stage for c in eng.candidates(_approach(4, 46.5, 2.3, 2.3))] == [WARNING]  # 3.5 m past where it stood
    queued = _with_hold_line()  # one that stood 25 m behind the line (second in a queue) moves up: caution only
    assert queued.candidates(_approach(0, 75.0, 0.0, 0.0)) == []
    assert [c.stage for c in queued.candidates(_approach(4, 70.0, 2.3, 2.3))] == [CAUTION]


def _arrival_and_held(t: int, arrival_out_m: float, gap_m: float, entrant_speed: float, alt_ft: float = 0.0) -> TickPrediction:
    """An arrival ``arrival_out_m`` short of the paved end on the extended centreline at 60 m/s (on short final within
    900 m), and an aircraft
    ``gap_m`` outside the strip edge (1800 m along) that moves towards the runway at ``entrant_speed`` at
    ``alt_ft``."""
    a, y = 500.0 - arrival_out_m, -(30.0 + gap_m)
    return TickPrediction(t, np.array([1, 2]), np.array([0, 0]), np.array([[a, 0.0], [1800.0, y]]),
                          np.zeros((2, 1, F, 2)), np.ones((2, 1)), np.array([300.0, alt_ft]),
                          np.array([60.0, entrant_speed]), np.array([[a - 60.0, 0.0], [1800.0, y - entrant_speed]]))


def test_state_logic_takes_no_departure_after_lift_off_for_an_entrant() -> None:
    # a departure climbing out over a runway with an arrival on its final (as fast as a missed hold-short, 20 m from
    # the strip edge, but 300 ft up) is no entrant; the same on the ground is warned
    assert _with_hold_line().candidates(_arrival_and_held(0, 600.0, 20.0, 80.0, alt_ft=300.0)) == []
    assert [c.stage for c in _with_hold_line().candidates(_arrival_and_held(0, 600.0, 20.0, 80.0))] == [WARNING]


def test_a_departure_climbing_out_over_its_runway_uses_it_no_more() -> None:
    """The roll of ``_approach`` 300 ft up: climbing by 25 ft a second it is no user, so an aircraft 15 m from the strip
    edge at 10 m/s is not warned against it; descending like an arrival, or on its first tick (no climb seen yet), or
    climbing by less than ``CLIMBING_FTPS``, it still uses the runway."""
    def at(t: int, alt_ft: float) -> TickPrediction:
        return dataclasses.replace(_approach(t, 15.0 - 10.0 * t, 10.0, 10.0), alt_ft=np.array([alt_ft, 0.0]))

    def stages(alts: tuple) -> list:
        eng = _state_logic()
        return [[c.stage for c in eng.candidates(at(t, a))] for t, a in enumerate(alts)]

    assert stages((275.0, 300.0)) == [[WARNING], []]  # climbing out from the second tick on
    assert stages((325.0, 300.0)) == [[WARNING], [WARNING]]  # descending
    assert stages((297.0, 300.0)) == [[WARNING], [WARNING]]  # 3 ft in a second: level
    assert CLIMBING_FTPS == 5.0


def test_alert_engine_takes_incursions_from_the_state_logic_and_separation_from_the_modes() -> None:
    """What ``descent live`` runs by default: one tracker, the state logic's incursion stages, the modes'
    separation conflicts."""
    from descent_pyg.live.alerts import SEPARATION, AlertEngine

    cfg = dataclasses.replace(LiveConfig(), confirm_ticks=1)
    tracker = AlertTracker(FRAME, cfg)
    eng = AlertEngine(ZONES, tracker, cfg, incursions=StateLogicEngine(ZONES, tracker, cfg).candidates)
    tick = _approach(0, 15.0, 10.0, 10.0)  # the state logic warns: 10 m/s, 15 m from the strip edge
    steps = np.arange(1, F + 1, dtype=float)[:, None]
    tick = dataclasses.replace(tick, modes=np.stack([tick.pos[0] + [50.0, 0.0] * steps, tick.pos[0] + [50.0, 0.0] * steps + [0.0, 20.0]])[:, None])
    eng(tick)  # the modes: the two 20 m apart from the next second on
    kinds = {(a.kind, a.stage) for a in tracker.open.values()}
    assert (INCURSION, WARNING) in kinds and {k for k, _ in kinds} == {INCURSION, SEPARATION}
    assert [a.prob for a in tracker.open.values() if a.kind == INCURSION] == [1.0]  # the state logic's warning


def test_live_refuses_an_unknown_incursion_alert_source(tmp_path: Path) -> None:
    import pytest

    from descent_pyg.core.errors import DescentInputError
    from descent_pyg.live.session import run_session

    with pytest.raises(DescentInputError, match="incursion alert source"):
        run_session(tmp_path / "none.pt", "KMDW", "-", None, None, incursion_alerts="rules")


def test_leaving_a_holding_position_while_the_runway_was_free_is_a_caution_once_it_is_in_use() -> None:
    hold = np.array([[1800.0, -75.0]])  # a holding position 45 m outside the strip at 1800 m
    cfg = dataclasses.replace(LiveConfig(), confirm_ticks=1)

    def run(left_hold_caution: bool) -> list:
        logic = StateLogicEngine(ZONES, AlertTracker(FRAME, cfg), cfg,
                                 StateLogicConfig(left_hold_caution=left_hold_caution, passed_hold_m=0.0),
                                 RunwayHolds.from_points(hold, ZONES, cfg.runway_half_width_m, 150.0))
        stages = []
        for t, (y, v) in enumerate([(-75.0, 0.0), (-75.0, 0.0), (-74.0, 1.0), (-72.0, 2.0), (-69.0, 3.0)]):
            # an aircraft waits at the holding position, then taxis on at 1-3 m/s: 1 m, 3 m, 6 m moved; the
            # runway is free until an arrival is on short final from the third second
            users = [[3000.0 - 60.0 * t, 0.0]] if t >= 2 else [[9000.0, 9000.0]]
            tick = TickPrediction(t, np.array([1, 2]), np.array([0, 0]), np.array(users + [[1800.0, y]]),
                                  np.zeros((2, 1, F, 2)), np.ones((2, 1)), np.zeros(2), np.array([60.0, v]),
                                  np.array([[users[0][0] + 60.0, users[0][1]], [1800.0, y - v]]))
            stages.append([c.stage for c in logic.candidates(tick)])
        return stages

    # it stood while the runway was free, so the held-agent warning does not apply; 1.6 m/s² is never needed
    assert run(False) == [[], [], [], [], []]
    assert run(True) == [[], [], [], [CAUTION], [CAUTION]]  # from 3 m off the holding position


def test_taxiing_past_a_holding_position_towards_the_runway_in_use_is_a_caution() -> None:
    hold = np.array([[1800.0, -75.0]])  # 45 m outside the strip at 1800 m
    holds = RunwayHolds.from_points(hold, ZONES, 30.0, 150.0)
    assert holds.passed(0, np.array([1800.0, -72.0]), np.array([0.0, 5.0]), 15.0, 20.0)  # 3 m past it
    assert not holds.passed(0, np.array([1800.0, -80.0]), np.array([0.0, 5.0]), 15.0, 20.0)  # 5 m before it
    assert not holds.passed(0, np.array([1800.0, -50.0]), np.array([0.0, 5.0]), 15.0, 20.0)  # 25 m past it
    assert not holds.passed(0, np.array([1800.0, -72.0]), np.array([0.0, -5.0]), 15.0, 20.0)  # leaving the runway
    cfg = dataclasses.replace(LiveConfig(), confirm_ticks=1)

    def stages(y: float, passed_hold_m: float, v: float = 2.0, v_before: float = 2.0) -> list:
        logic = StateLogicEngine(ZONES, AlertTracker(FRAME, cfg), cfg, StateLogicConfig(passed_hold_m=passed_hold_m),
                                 holds)
        # a roll on the runway, and an aircraft taxiing towards it at v_before m/s, then at v (2 m/s creeping:
        # 0.05 m/s² stops it at the edge)
        out = []
        for t, (y_t, v_t) in enumerate([(y - v, v_before), (y, v)]):
            tick = TickPrediction(t, np.array([1, 2]), np.array([0, 0]), np.array([[1000.0, 0.0], [1800.0, y_t]]),
                                  np.zeros((2, 1, F, 2)), np.ones((2, 1)), np.zeros(2), np.array([50.0, v_t]),
                                  np.array([[950.0, 0.0], [1800.0, y_t - v_t]]))
            out = [c.stage for c in logic.candidates(tick)]
        return out

    assert stages(-80.0, 20.0) == [] and stages(-72.0, 0.0) == []
    assert stages(-72.0, 20.0) == [CAUTION]
    assert stages(-72.0, 20.0, v=2.0, v_before=3.0) == []  # braking (by 1 m/s²) past the line: it may stop there
    assert stages(-72.0, 20.0, v=6.0, v_before=6.0) == []  # faster than a creeper (and stopping needs 0.4 m/s²)
    assert stages(-72.0, 20.0, v=3.0, v_before=2.0) == [CAUTION]  # gaining speed past it


def _two_entering(departure: tuple, crosser: tuple, crosser_along_mps: float = 0.0) -> TickPrediction:
    """Two taxiing aircraft beside the runway and no one on it: a departure that turns onto it near its 500 m end
    and a crosser at 1800 m, each given as (gap to the strip edge, m; speed towards it, m/s). The crosser also moves
    ``crosser_along_mps`` along the runway, away from the departure."""
    (gd, vd), (gc, vc) = departure, crosser
    pos = np.array([[520.0, -(30.0 + gd)], [1800.0, -(30.0 + gc)]])
    prev = pos - np.array([[0.0, vd], [crosser_along_mps, vc]])
    return TickPrediction(0, np.array([1, 2]), np.array([0, 0]), pos, np.zeros((2, 1, F, 2)), np.ones((2, 1)),
                          np.zeros(2), np.linalg.norm(pos - prev, axis=1), prev)


def test_two_agents_entering_one_runway_at_once_are_warned_before_either_is_on_it() -> None:
    def stages(departure: tuple, crosser: tuple, along: float = 0.0) -> list:
        return [(c.agents, c.stage) for c in _state_logic().candidates(_two_entering(departure, crosser, along))]

    # a departure 10 m from the strip edge at 8 m/s (3.2 m/s² to stop) and a crosser 20 m out at 12 m/s (3.6):
    # one warning for the pair, whichever way round, also while the crosser runs along the runway away from it
    assert stages((10.0, 8.0), (20.0, 12.0)) == [((1, 2), WARNING)]
    assert stages((10.0, 8.0), (20.0, 12.0), along=6.0) == [((1, 2), WARNING)]
    # the crosser holds short, or brakes to a stop 60 m out (3 m/s: 0.08 m/s²): it enters nothing, and the
    # departure alone has no other user of the runway
    assert stages((10.0, 8.0), (20.0, 0.0)) == [] and stages((10.0, 8.0), (60.0, 3.0)) == []
    # the departure creeps up to its line-up (2 m/s, 30 m out: 0.07 m/s²): it puts the runway in use for no one
    assert stages((30.0, 2.0), (20.0, 12.0)) == []
    cfg = dataclasses.replace(LiveConfig(), confirm_ticks=1)  # switched off (two crossings cleared at once)
    off = StateLogicEngine(ZONES, AlertTracker(FRAME, cfg), cfg, StateLogicConfig(entering_together=False))
    assert off.candidates(_two_entering((10.0, 8.0), (20.0, 12.0))) == []


def test_a_state_logic_warning_opens_at_its_first_tick_where_predicted_conflicts_wait_for_a_second() -> None:
    cfg = LiveConfig()  # confirm_ticks 2
    tracker = AlertTracker(FRAME, cfg)
    tick = _approach(0, 15.0, 10.0, 10.0)  # 10 m/s, 15 m from the strip edge: the state logic warns
    tracker.update(0, StateLogicEngine(ZONES, tracker, cfg).candidates(tick))
    assert [(a.stage, a.first_t) for a in tracker.open.values()] == [(WARNING, 0)]
    two = AlertTracker(FRAME, cfg)  # the same conflict from a predictor: open at its second tick
    for t in range(2):
        two.update(t, [Candidate(INCURSION, (1, 2), ZONES.names[0], 1.0, 1, np.zeros(2))])
        assert len(two.open) == t
    waits = StateLogicEngine(ZONES, AlertTracker(FRAME, cfg), cfg, StateLogicConfig(confirm_ticks=2))
    waits.tracker.update(0, waits.candidates(tick))
    assert waits.tracker.open == {}

"""The state logic's cautions confirmed into warnings by the predicted modes (``--incursion-alerts confirmed``)."""

from __future__ import annotations

import dataclasses

import numpy as np

from descent_pyg.live.alerts import CAUTION, INCURSION, SEPARATION, WARNING, AlertEngine, AlertTracker
from descent_pyg.live.confirmed_logic import CONFIRMED_CAP, ConfirmedStateLogic
from descent_pyg.live.config import LiveConfig
from descent_pyg.live.predict import TickPrediction
from descent_pyg.live.state_logic import StateLogicEngine
from test_live_alert_stages import FRAME, ZONES, F, _approach


def _with_modes(tick: TickPrediction, entrant_enters: bool) -> TickPrediction:
    """``tick`` (a roll along the runway, an aircraft approaching its strip) with one mode each: the roll goes on at
    50 m/s; the aircraft keeps 10 m/s onto the runway, or stops where it is."""
    steps = np.arange(1, F + 1, dtype=float)[:, None]
    roll = tick.pos[0] + np.array([50.0, 0.0]) * steps
    entrant = tick.pos[1] + (np.array([0.0, 10.0]) * steps if entrant_enters else 0.0 * steps)
    return dataclasses.replace(tick, modes=np.stack([roll, entrant])[:, None])


def _engine() -> tuple:
    cfg = dataclasses.replace(LiveConfig(), confirm_ticks=1)
    tracker = AlertTracker(FRAME, cfg)
    logic = ConfirmedStateLogic(StateLogicEngine(ZONES, tracker, cfg), ZONES, cfg, tracker)
    return AlertEngine(ZONES, tracker, cfg, incursions=logic), tracker, logic


def test_a_caution_the_modes_confirm_is_a_warning_and_one_they_deny_stays_a_caution() -> None:
    tick = _approach(0, 30.0, 10.0, 10.0)  # the state logic alone: a caution (1.7 m/s² to stop at the edge)
    assert [c.stage for c in StateLogicEngine(ZONES, None, LiveConfig()).candidates(tick)] == [CAUTION]
    for enters, stage, prob in ((True, WARNING, CONFIRMED_CAP), (False, CAUTION, 0.0)):
        engine, tracker, _ = _engine()
        engine(_with_modes(tick, enters))
        (alert,) = [a for a in tracker.open.values() if a.kind == INCURSION]
        assert (alert.stage, alert.prob) == (stage, prob)


def test_the_state_logic_warnings_stand_whatever_the_modes_say() -> None:
    _, _, logic = _engine()
    (cand,) = logic(_with_modes(_approach(0, 15.0, 10.0, 10.0), entrant_enters=False))  # 3.3 m/s² to stop: warning
    assert (cand.stage, cand.prob) == (WARNING, 1.0)


def test_the_warning_threshold_applies_to_the_predicted_probability() -> None:
    tick = _approach(0, 30.0, 10.0, 10.0)
    enters, stops = _with_modes(tick, True), _with_modes(tick, False)
    # the entrant: onto the runway with probability 0.6, stopping with 0.4
    two = dataclasses.replace(enters, modes=np.concatenate([enters.modes, stops.modes], 1),
                              probs=np.array([[0.5, 0.5], [0.6, 0.4]]))
    stages = {}
    for threshold in (0.5, 0.95):
        cfg = dataclasses.replace(LiveConfig(), confirm_ticks=1)
        tracker = AlertTracker(FRAME, cfg)
        logic = ConfirmedStateLogic(StateLogicEngine(ZONES, tracker, cfg), ZONES, cfg, tracker, warning_probability=threshold)
        (cand,) = logic(two)
        stages[threshold] = (cand.stage, round(cand.prob, 3))
    assert stages == {0.5: (WARNING, 0.6), 0.95: (CAUTION, 0.6)}


def test_modes_given_on_demand_are_asked_for_at_caution_ticks_only_and_stage_as_carried_ones() -> None:
    asked = []

    def modes(state: TickPrediction) -> TickPrediction:
        asked.append(state.pos[1, 1])
        return _with_modes(state, entrant_enters=True)

    def lazy() -> ConfirmedStateLogic:
        cfg = dataclasses.replace(LiveConfig(), confirm_ticks=1)
        tracker = AlertTracker(FRAME, cfg)
        return ConfirmedStateLogic(StateLogicEngine(ZONES, tracker, cfg), ZONES, cfg, tracker, modes=modes)

    assert lazy()(_approach(0, 400.0, 10.0, 10.0)) == [] and asked == []  # 400 m off the strip: no caution
    caution = _approach(0, 30.0, 10.0, 10.0)
    (cand,) = lazy()(caution)  # the tick's own modes (standing still) are not read
    assert asked == [caution.pos[1, 1]] and (cand.stage, cand.prob) == (WARNING, CONFIRMED_CAP)
    _, _, carried = _engine()
    (same,) = carried(_with_modes(caution, entrant_enters=True))
    assert (same.key, same.stage, same.prob) == (cand.key, cand.stage, cand.prob)


def test_an_engine_without_separations_raises_incursions_only() -> None:
    tick = _with_modes(_approach(0, 30.0, 10.0, 10.0), entrant_enters=True)
    for separations in (True, False):
        cfg = dataclasses.replace(LiveConfig(), confirm_ticks=1, sep_aircraft_m=150.0)  # 800 m apart now, 100 m in 16 s
        tracker = AlertTracker(FRAME, cfg)
        AlertEngine(ZONES, tracker, cfg, separations=separations)(tick)
        kinds = {a.kind for a in tracker.open.values()}
        assert kinds == ({INCURSION, SEPARATION} if separations else {INCURSION})


def test_a_caution_waits_for_a_second_tick_and_a_state_logic_warning_does_not() -> None:
    """With the default two-tick confirmation: the caution that the modes make a warning opens at its second tick,
    as a predicted conflict does; the state logic's own warning opens at once."""
    def opened(ticks: list) -> list:
        cfg = LiveConfig()  # confirm_ticks 2
        tracker = AlertTracker(FRAME, cfg)
        engine = AlertEngine(ZONES, tracker, cfg, incursions=ConfirmedStateLogic(StateLogicEngine(ZONES, tracker, cfg),
                                                                                ZONES, cfg, tracker))
        out = []
        for tick in ticks:
            engine(_with_modes(_approach(*tick), entrant_enters=True))
            out.append([a.stage for a in tracker.open.values() if a.kind == INCURSION])
        return out

    # held 20 m from the strip edge, then moving off at 1.5 m/s (11-13 s from the edge): cautions the modes confirm
    assert opened([(0, 20.0, 0.0, 0.0), (5, 19.0, 1.5, 1.0), (6, 17.5, 1.5, 1.5)]) == [[], [], [WARNING]]
    assert opened([(0, 15.0, 10.0, 10.0)]) == [[WARNING]]  # 3.3 m/s² to stop: the state logic's warning

"""Alert logic edge cases on a synthetic one-runway field: confirmation, lead-time cap, holding entrants."""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np
import pytest

from descent_pyg.cli.live_cmd import live_config
from descent_pyg.core.airports import get_airport
from descent_pyg.core.errors import DescentInputError
from descent_pyg.live.alerts import INCURSION, AlertEngine, AlertTracker, incursion_candidates
from descent_pyg.live.config import LiveConfig
from descent_pyg.live.predict import TickPrediction
from descent_pyg.live.zones import RunwayZones

F = 50
ZONES = RunwayZones(["09/27"], np.array([[0.0, 0.0]]), np.array([[1.0, 0.0]]), np.array([[500.0, 2500.0]]))


def _tick(t: int, entrant_speed: float, start_s: float = 0.0) -> TickPrediction:
    """A landing roll along the runway and an aircraft 100 m to its side, 1400 m ahead of it (the roll has not
    passed it when it enters), that drives onto it at 5 m/s after ``start_s`` seconds (standing ``entrant_speed``
    now; one mode each)."""
    steps = np.arange(1, F + 1, dtype=float)
    roll = np.stack([1000.0 + 50.0 * steps, np.zeros(F)], -1)
    drive = np.stack([np.full(F, 2400.0), -100.0 + 5.0 * np.clip(steps - start_s, 0.0, None)], -1)
    modes = np.stack([roll, drive])[:, None]  # [2, k=1, F, 2]
    return TickPrediction(t, np.array([1, 2]), np.array([0, 0]), np.array([[1000.0, 0.0], [2400.0, -100.0]]), modes,
                          np.ones((2, 1)), np.zeros(2), np.array([50.0, entrant_speed]),
                          np.array([[950.0, 0.0], [2400.0, -100.0]]))


def _engine(**changes) -> AlertEngine:
    cfg = dataclasses.replace(LiveConfig(), **changes)
    return AlertEngine(ZONES, AlertTracker(get_airport("KMDW").frame, cfg), cfg)


def test_incursion_is_predicted_and_waits_for_a_holding_entrant() -> None:
    cands = incursion_candidates(_tick(0, 5.0), ZONES, LiveConfig(), set())
    assert [(c.kind, c.agents) for c in cands] == [(INCURSION, (1, 2))]
    assert 10 <= cands[0].step <= 20  # the entrant reaches the strip edge (30 m) after 14 s
    held = dataclasses.replace(LiveConfig(), entrant_moving_mps=1.0)
    assert incursion_candidates(_tick(0, 0.0), ZONES, held, set()) == []
    assert len(incursion_candidates(_tick(0, 2.0), ZONES, held, set())) == 1


def test_confirmation_opens_after_consecutive_ticks_only() -> None:
    eng = _engine(confirm_ticks=3)
    for t in range(2):
        eng(_tick(t, 5.0))
    assert not eng.tracker.open
    eng(_tick(2, 5.0))
    (alert,) = [a for a in eng.tracker.open.values() if a.kind == INCURSION]  # (the roll also closes on it: separation)
    assert alert.first_t == 2
    eng = _engine(confirm_ticks=3)  # a broken streak starts again
    for t, speed in enumerate([5.0, 5.0, 5.0]):
        if t == 1:
            eng(TickPrediction(t, *[x[:1] for x in dataclasses.astuple(_tick(t, speed))[1:]]))  # the entrant unseen
        else:
            eng(_tick(t, speed))
    assert not eng.tracker.open


def test_lead_cap_defers_distant_conflicts_and_keeps_open_ones() -> None:
    eng = _engine(max_lead_s=10.0, confirm_ticks=1)
    eng(_tick(0, 5.0, start_s=8.0))  # conflict ~22 s ahead: not yet
    assert not eng.tracker.open
    eng(_tick(1, 5.0))  # ~14 s ahead: still beyond 10 s
    assert not eng.tracker.open
    eng = _engine(max_lead_s=15.0, confirm_ticks=1)
    eng(_tick(0, 5.0))
    assert len(eng.tracker.open) == 1
    eng(_tick(1, 5.0, start_s=8.0))  # an open episode follows its conflict beyond the cap
    (alert,) = eng.tracker.open.values()
    assert alert.t == 1 and alert.t_conflict > 1 + 15


def test_context_agents_option_is_checked() -> None:
    args = argparse.Namespace(silence_s=None, min_probability=None, context_agents=8)
    assert live_config(args).context_agents == 8
    with pytest.raises(DescentInputError, match="context-agents"):
        live_config(argparse.Namespace(silence_s=None, min_probability=None, context_agents=-1))


# A second runway, 18/36, crossing 09/27 at x = 1500 m (its paved part from y = -1000 to +1000 m).
CROSSED = RunwayZones(["09/27", "18/36"], np.array([[0.0, 0.0], [1500.0, -1500.0]]), np.array([[1.0, 0.0], [0.0, 1.0]]),
                      np.array([[500.0, 2500.0], [500.0, 2500.0]]))


def test_crossing_runways_meet_where_their_centrelines_cross() -> None:
    assert CROSSED.cross_at[0, 1] == pytest.approx(1500.0) and CROSSED.cross_at[1, 0] == pytest.approx(1500.0)
    assert np.isnan(np.diag(CROSSED.cross_at)).all()
    parallel = RunwayZones(["09L", "09R"], np.array([[0.0, 0.0], [0.0, 300.0]]), np.array([[1.0, 0.0], [1.0, 0.0]]),
                           np.array([[500.0, 2500.0], [500.0, 2500.0]]))
    assert np.isnan(parallel.cross_at).all()


def test_real_kmdw_runways_meet_at_one_point_per_crossing_pair() -> None:
    from descent_pyg.maps.airfield import load_airfield

    zones = RunwayZones.from_airfield(load_airfield("KMDW"))
    i, j = np.nonzero(np.isfinite(zones.cross_at))
    assert len(i) >= 2 and (np.isfinite(zones.cross_at) == np.isfinite(zones.cross_at.T)).all()
    here = zones.origin[i] + zones.axis[i] * zones.cross_at[i, j, None]
    there = zones.origin[j] + zones.axis[j] * zones.cross_at[j, i, None]
    assert np.abs(here - there).max() < 1.0  # the two arc positions name the same point
    assert ((zones.cross_at[i, j] >= zones.paved[i, 0]) & (zones.cross_at[i, j] <= zones.paved[i, 1])).all()


def _roll_north(y0: float, speed: float) -> np.ndarray:
    """``[F+2, 2]``: previous, now, then F seconds along 18/36 (x = 1500) from ``y0`` at ``speed``."""
    steps = np.arange(-1, F + 1, dtype=float)
    return np.stack([np.full(F + 2, 1500.0), y0 + speed * steps], -1)


def test_a_roll_uses_a_crossing_runway_until_it_has_passed_the_intersection() -> None:
    from descent_pyg.live.zones import runway_use

    toward = _roll_north(-900.0, 20.0)  # reaches y = 0 after 45 s
    occ, via = runway_use(toward, CROSSED, LiveConfig())  # [R, T], [R, R, T]: via[0, 1] = uses 09/27 through 18/36
    assert occ[1].all() and not occ[0, :44].any()
    assert via[0, 1, :46].all()  # through the intersection...
    assert not via[0, 1, 48:].any()  # ...and no longer once past it by more than the half width
    assert not via[1].any() and not via[:, 0].any()  # only 09/27 through 18/36
    standing = _roll_north(200.0, 0.0)  # lined up beyond the intersection, no direction yet
    assert runway_use(standing, CROSSED, LiveConfig())[1][0, 1].all()
    away = _roll_north(200.0, 20.0)
    assert not runway_use(away, CROSSED, LiveConfig())[1][0, 1].any()
    taxi = _roll_north(-900.0, 10.0)  # taxiing along 18/36 towards the intersection: uses 18/36 only
    occ, via = runway_use(taxi, CROSSED, LiveConfig())
    assert occ[1].all() and not via[0, 1, :80].any()
    across = np.stack([1500.0 + 8.0 * np.arange(-1, F + 1, dtype=float) - 20.0, np.full(F + 2, -900.0)], -1)
    occ, via = runway_use(across, CROSSED, LiveConfig())  # crossing 18/36 at right angles: no speed along it
    assert occ[1, :3].all() and not via[0].any()


def _takeoff_north(y0: float, v0: float, accel: float = 2.0) -> np.ndarray:
    """``[F+2, 2]``: previous, now, then F seconds along 18/36 (x = 1500) from ``y0``, at ``v0`` now and gaining
    ``accel`` m/s per second."""
    steps = np.arange(-1, F + 1, dtype=float)
    return np.stack([np.full(F + 2, 1500.0), y0 + v0 * steps + 0.5 * accel * steps ** 2], -1)


def test_a_take_off_uses_the_whole_crossed_runway_a_landing_its_intersection() -> None:
    from descent_pyg.maps.runway_zones import VIA_INTERSECTION, VIA_RUNWAY
    from descent_pyg.live.zones import runway_use

    landing = runway_use(_roll_north(-900.0, 20.0), CROSSED, LiveConfig())[1][0, 1]  # [T] uses 09/27 through 18/36
    assert (landing[2:46] == VIA_INTERSECTION).all()
    takeoff = runway_use(_takeoff_north(-900.0, 20.0), CROSSED, LiveConfig())[1][0, 1]
    reach = int(np.argmax(_takeoff_north(-900.0, 20.0)[:, 1] > 30.0))  # the first point past the intersection
    assert (takeoff[2:reach] == VIA_RUNWAY).all() and not takeoff[reach + 1:].any()
    assert (runway_use(_roll_north(200.0, 0.0), CROSSED, LiveConfig())[1][0, 1] == VIA_RUNWAY).all()  # lined up


def _crossing_tick(roll_y0: float, entrant_x: float = 1560.0, accel: float = 0.0) -> TickPrediction:
    """An aircraft driving onto 09/27 at ``entrant_x`` (14 s to the strip edge; 60 m from 18/36's centreline by
    default, inside its holding positions) while an aircraft rolls on 18/36 at 20 m/s, gaining ``accel`` m/s per
    second (0: a landing roll; 2: a take-off)."""
    roll = _takeoff_north(roll_y0, 20.0, accel)
    steps = np.arange(-1, F + 1, dtype=float)
    drive = np.stack([np.full(F + 2, entrant_x), -100.0 + 5.0 * steps], -1)
    paths = np.stack([roll, drive])
    return TickPrediction(0, np.array([1, 2]), np.array([0, 0]), paths[:, 1], paths[:, None, 2:], np.ones((2, 1)),
                          np.zeros(2), np.array([20.0, 5.0]), paths[:, 0])


def test_entering_a_runway_at_the_intersection_that_a_crossing_roll_heads_for_is_an_incursion() -> None:
    (cand,) = incursion_candidates(_crossing_tick(-900.0), CROSSED, LiveConfig(), set())
    assert (cand.kind, cand.agents, cand.runway) == (INCURSION, (1, 2), "09/27")
    assert 10 <= cand.step <= 20 and cand.xy[0] == pytest.approx(1560.0)  # the entrant's place, on 09/27
    # the roll has passed the intersection (y = 0) before the entrant gets there: no conflict
    assert incursion_candidates(_crossing_tick(100.0), CROSSED, LiveConfig(), set()) == []
    # crossing 09/27 700 m from the intersection: out of a landing's way, as the simulator allows
    assert incursion_candidates(_crossing_tick(-900.0, entrant_x=2200.0), CROSSED, LiveConfig(), set()) == []
    # but a take-off owns every runway it will cross until it has passed it (the simulator's runway locks)
    (cand,) = incursion_candidates(_crossing_tick(-1500.0, entrant_x=2200.0, accel=2.0), CROSSED, LiveConfig(), set())
    assert (cand.agents, cand.runway) == ((1, 2), "09/27") and cand.xy[0] == pytest.approx(2200.0)
    # without the crossing runway there is nothing to conflict with
    assert incursion_candidates(_crossing_tick(-900.0), ZONES, LiveConfig(), set()) == []


def test_the_state_logic_confines_a_crossing_roll_to_its_intersection() -> None:
    """A missed hold-short of 09/27 while a landing on 18/36 rolls towards their intersection: a warning at the
    intersection (60 m from 18/36's centreline), nothing 700 m away from it; a take-off: a warning there too."""
    from descent_pyg.live.alerts import WARNING, AlertTracker
    from descent_pyg.live.state_logic import StateLogicEngine

    cfg = dataclasses.replace(LiveConfig(), confirm_ticks=1)

    def tick(t: int, x: float, roll_prev: float, roll_now: float) -> TickPrediction:
        pos = np.array([[1500.0, roll_now], [x, -45.0]])  # the roll short of y = 0; the entrant 15 m off the strip
        prev = np.array([[1500.0, roll_prev], [x, -55.0]])  # closing at 10 m/s
        return TickPrediction(t, np.array([1, 2]), np.array([0, 0]), pos, np.zeros((2, 1, F, 2)), np.ones((2, 1)),
                              np.zeros(2), np.array([roll_now - roll_prev, 10.0]), prev)

    stages = {}
    for x in (1560.0, 2200.0):  # a landing at a steady 30 m/s
        eng = StateLogicEngine(CROSSED, AlertTracker(get_airport("KMDW").frame, cfg), cfg)
        eng.candidates(tick(0, x, -660.0, -630.0))
        stages[x] = [(c.runway, c.stage) for c in eng.candidates(tick(1, x, -630.0, -600.0))]
    assert stages == {1560.0: [("09/27", WARNING)], 2200.0: []}
    # a take-off gaining 2 m/s per second owns all of 09/27 until it has passed the intersection
    eng = StateLogicEngine(CROSSED, AlertTracker(get_airport("KMDW").frame, cfg), cfg)
    assert eng.candidates(tick(0, 2200.0, -658.0, -630.0)) == []  # one second seen: its speed change is not known
    assert [(c.runway, c.stage) for c in eng.candidates(tick(1, 2200.0, -630.0, -600.0))] == [("09/27", WARNING)]

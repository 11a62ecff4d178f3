"""State estimation of raw feeds: the constant-velocity Kalman filter, jump gating, sparse reports, data age and
staleness, and agent identity by icao24 and callsign."""

from __future__ import annotations

import numpy as np
import pytest

from descent_pyg.core import keys as K
from descent_pyg.core.airports import get_airport
from descent_pyg.live.estimate import CvKalman, FilterParams, velocity_xy
from descent_pyg.live.feed import BadLine, Report
from descent_pyg.live.tracks import TrackStore

KMDW = get_airport("KMDW")
T0 = 1672574400.0


def test_filter_has_no_lag_on_a_straight_track() -> None:
    """Along a 30 m/s straight line with 3 m noise the estimate stays centred on the truth (a trailing mean of
    5 would sit 60 m behind)."""
    rng = np.random.default_rng(0)
    kf = CvKalman()
    v = np.array([0.0, 30.0])
    errs = []
    for k in range(60):
        truth = v * k
        z = truth + rng.normal(0.0, 3.0, 2)
        assert kf.accepts(float(k), z)
        kf.update(float(k), z, v + rng.normal(0.0, 0.5, 2))
        errs.append(kf.position_at(float(k)) - truth)
    along = np.array(errs)[10:, 1]
    assert abs(along.mean()) < 1.5 and np.abs(np.array(errs)[10:]).max() < 10.0
    assert np.allclose(kf.position_at(70.0), v * 70, atol=25.0)  # 11 s along the velocity (its error ~1 m/s)


def test_velocity_from_speed_and_track() -> None:
    assert np.allclose(velocity_xy(3600 / 1852, 90.0), [0.0, 1.0], atol=1e-12)  # 1 m/s east
    assert np.allclose(velocity_xy(3600 / 1852, 0.0), [1.0, 0.0], atol=1e-12)


def test_gate_rejects_a_jump_and_restarts_after_repeated_misses() -> None:
    p = FilterParams()
    kf = CvKalman(p)
    for k in range(5):
        kf.update(float(k), np.array([10.0 * k, 0.0]), np.array([10.0, 0.0]))
    assert not kf.accepts(5.0, np.array([50.0 + 500.0, 0.0]))  # a 500 m multipath jump
    assert kf.accepts(5.0, np.array([50.0 + 20.0, 0.0]))  # noise and turns within the gate
    assert kf.gate_radius(10.0) == pytest.approx(p.gate_m + 150.0)
    far = np.array([2000.0, 0.0])
    results = [kf.accepts(6.0 + k, far) for k in range(p.gate_resets)]
    assert results == [False] * (p.gate_resets - 1) + [True]  # the track itself was wrong: restart


def _rep(t: float, north_m: float, speed_kt: float = 19.438, code: str = "abc123", callsign: str = "",
         east_m: float = 0.0) -> Report:
    lat, lon = KMDW.frame.metric_to_latlon(np.array([north_m - 400.0, east_m]))
    return Report(t, int(code, 16), float(lat), float(lon), 0.0, speed_kt, 0.0, 0, True, 1, None, code, callsign, True)


def test_sparse_reports_fill_the_history_and_flag_staleness() -> None:
    """A report every 10 s at 10 m/s north: the history between reports is interpolated ([INT]), the seconds after
    the newest report extrapolated, the data age carried, and the agent stale past ``stale_s``."""
    store = TrackStore(KMDW, (0.0, 2620.0), hist_len=10, stale_s=11.0, silence_s=15.0)
    for k in range(4):
        store.add(_rep(T0 + 10 * k, 100.0 * k))
    win = store.window(int(T0) + 36)
    assert win.num_agents == 1 and win.org[0].sum() == 1 and win.present[0].all()  # one [ORG] in 10 s
    x = win.seq[0, :, K.SEQ_X] * 1000.0 + 400.0
    assert np.allclose(x, 10.0 * np.arange(27, 37), atol=2.0)  # interpolated, then extrapolated to the tick
    assert win.age_s[0] == pytest.approx(6.0) and not win.stale[0] and win.velocity[0]
    late = store.window(int(T0) + 42)
    assert late.stale[0] and late.age_s[0] == pytest.approx(12.0)
    x_late = late.seq[0, -2:, K.SEQ_X] * 1000.0 + 400.0
    assert x_late[0] == pytest.approx(x_late[1])  # extrapolation stops at the stale limit
    store.expire(int(T0) + 46)
    assert not store.tracks


def test_a_new_agent_with_velocity_has_a_full_history() -> None:
    store = TrackStore(KMDW, (0.0, 2620.0), hist_len=10)
    store.add(_rep(T0, 0.0))
    win = store.window(int(T0))
    assert win.present[0].all() and win.org[0].tolist() == [False] * 9 + [True] and win.velocity[0]
    x = win.seq[0, :, K.SEQ_X] * 1000.0 + 400.0
    assert np.allclose(x, 10.0 * np.arange(-9, 1), atol=0.5)  # extrapolated back along the reported velocity


def test_position_jump_leaves_the_track_alone() -> None:
    store = TrackStore(KMDW, (0.0, 2620.0), hist_len=10)
    for k in range(8):
        store.add(_rep(T0 + k, 10.0 * k))
    before = store.window(int(T0) + 7).seq.copy()
    with pytest.raises(BadLine, match="position_jump"):
        store.add(_rep(T0 + 8, 80.0 + 500.0))
    assert np.array_equal(store.window(int(T0) + 7).seq, before)


def test_agents_by_icao24_and_callsign() -> None:
    """Two aircraft sharing an address are two agents when their callsigns differ; a report without a callsign
    goes to the nearer one; the first callsign of an address binds to its agent."""
    store = TrackStore(KMDW, (0.0, 2620.0), hist_len=10)
    a, b = _rep(T0, 0.0), _rep(T0 + 0.5, 5.0, callsign="SWA1")
    store.add(a)
    store.add(b)
    assert a.agent == b.agent == 0xABC123 and store.labels(a.agent) == ("abc123", "SWA1")  # bound
    c = _rep(T0 + 1, 10.0, callsign="DAL2", east_m=-500.0)  # same address, another callsign, 500 m away
    store.add(c)
    assert c.agent == 0xABC123 + (1 << 24) and store.labels(c.agent) == ("abc123", "DAL2")
    d = _rep(T0 + 2, 20.0, east_m=-500.0)  # no callsign, next to DAL2
    store.add(d)
    assert d.agent == c.agent
    assert sorted(store.window(int(T0) + 2).agent_ids.tolist()) == [0xABC123, 0xABC123 + (1 << 24)]

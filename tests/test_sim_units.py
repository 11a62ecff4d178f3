"""Unit tests of the simulator parts that need no map (kinematics, sensor, writer, locks, seeding)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from descent_pyg.core.airports import get_airport
from descent_pyg.sim.kinematics import curvature_cap, estimate_time, lookahead_limit, make_path, speed_update
from descent_pyg.sim.locks import RunwayLocks
from descent_pyg.sim.params import STREAM_SENSOR, rng_stream
from descent_pyg.sim.sensor import SensorParams, Truth, dropout_mask, observe_track, process_tracks, rolling_mean
from descent_pyg.sim.writer import mercator_box


def test_rolling_mean_matches_pandas_semantics():
    v = np.array([1.0, 4.0, 2.0, 8.0, 5.0, 7.0])
    ref = [np.mean(v[max(0, i - 2) : i + 3]) for i in range(len(v))]
    assert np.allclose(rolling_mean(v), ref)


def test_path_positions_stay_on_polyline_and_corner_slows():
    pts = np.array([[0.0, 0.0], [200.0, 0.0], [200.0, 200.0]])
    path = make_path(pts, 12.0, 0.7, 1.2)
    path.v_cap = np.minimum(path.v_cap, curvature_cap(path, 1.0, 15.0, 2.0))
    path.finalize()
    corner = np.argmin(np.abs(path.s - 200.0))
    assert path.v_lim[corner] < 6.0 and path.v_lim[0] == pytest.approx(12.0)
    for s in np.linspace(0, path.length, 57):
        x, y, _ = path.pose(float(s))
        assert min(abs(y), abs(x - 200.0)) < 1e-9
    # braking lookahead: reaching the corner cap from 12 m/s at 1.2 m/s² starts >= (144-v²)/2.4 m before
    i = np.flatnonzero(path.v_lim < 11.99)[0]
    assert 200.0 - path.s[i] >= (144.0 - path.v_lim[corner] ** 2) / 2.4 - 20.0


def test_lookahead_and_speed_update_respect_bounds():
    s = np.arange(0.0, 101.0, 5.0)
    cap = np.full(len(s), 20.0)
    cap[-1] = 0.0
    lim = lookahead_limit(s, cap, np.full(len(s), 2.0))
    assert np.allclose(lim[:-1] ** 2 - lim[1:] ** 2 <= 2.0 * 2.0 * 5.0 + 1e-9, True)
    assert speed_update(10.0, 0.0, 1.0, 2.0, 1.0) == 8.0 and speed_update(0.0, 9.0, 1.5, 2.0, 1.0) == 1.5


def test_estimate_time_of_takeoff_roll():
    path = make_path(np.array([[0.0, 0.0], [3000.0, 0.0]]), 80.0, 2.0, 3.0).finalize()
    t = estimate_time(path, 0.0, 1600.0)
    assert 38.0 <= t <= 45.0  # 1600 m from rest at 2 m/s² takes 40 s


def test_locks_exclusive_and_reservations():
    locks = RunwayLocks(2)
    locks.reserve(frozenset({0}), 7, 100.0, 200.0)
    assert locks.earliest_slot(frozenset({0}), 0.0, 50.0) == 0.0
    assert locks.earliest_slot(frozenset({0}), 60.0, 50.0) == 200.0
    assert locks.earliest_slot(frozenset({0}), 90.0, 30.0) == 200.0 and locks.earliest_slot(frozenset({1}), 90.0, 30.0) == 90.0
    locks.acquire(frozenset({0}), 1)
    assert not locks.is_free(frozenset({0}), 2) and locks.is_free(frozenset({1}), 2) and locks.is_free(frozenset({0}), 1)
    locks.release(frozenset({0}), 1, 10.0)
    assert locks.is_free(frozenset({0}), 2)


def test_lock_windows_first_come_first_served_per_runway():
    locks = RunwayLocks(3)
    # an arrival books runway 0 for [100, 190) and the runway its roll crosses (2) only for [140, 160)
    locks.reserve_windows({0: (0.0, 90.0), 2: (40.0, 60.0)}, 7, 100.0, priority=True)
    # a crossing of runway 2 that takes 30 s fits before the roll reaches the intersection ...
    assert locks.book({2: (0.0, 30.0)}, 8, 100.0) == 100.0
    # ... a second one does not: it gets the first free start, after the roll and the first crossing
    assert locks.book({2: (0.0, 30.0)}, 9, 100.0) == 160.0
    # a departure entering runway 0 after 20 s and leaving runway 1 after 5 s: offsets shift the start
    start = locks.book({1: (0.0, 5.0), 0: (20.0, 80.0)}, 10, 50.0)
    assert start == 170.0 and sorted(r[:2] for r in locks.reservations if r[2] == 10) == [(170.0, 175.0), (190.0, 250.0)]
    # a late starter must not cut into the arrival's window beyond the slack
    assert locks.window_free({2: (0.0, 30.0)}, 8, 100.0) and not locks.window_free({2: (0.0, 30.0)}, 8, 125.0)
    assert locks.window_free({2: (0.0, 30.0)}, 8, 125.0, slack=20.0)
    # releasing a runway that was passed drops only that runway's started reservations
    locks.acquire(frozenset({1, 0}), 10)
    locks.release(frozenset({1}), 10, 171.0)
    assert locks.owner == [10, None, None] and [r[:2] for r in locks.reservations if r[2] == 10] == [(190.0, 250.0)]


def test_dropouts_interpolated_linearly():
    rng = np.random.default_rng(0)
    p = SensorParams(pos_sigma_m=0.0, heading_sigma_deg=0.0, speed_sigma_kt=0.0, speed_rel_sigma=0.0, drop_start_p=0.1)
    n = 400
    t = np.arange(n)
    tr = Truth(1, 0, t, np.stack([t * 5.0, t * 0.0], -1), np.zeros(n), np.full(n, 5.0), np.zeros(n), np.ones(n, bool))
    obs = observe_track(tr, rng, p)
    assert (~obs["org"]).sum() > 10 and obs["org"][0] and obs["org"][-1]
    assert np.allclose(obs["x_m"], t * 5.0)  # a straight constant-speed track interpolates exactly
    keep = dropout_mask(1000, np.random.default_rng(1), p)
    assert 0.5 < keep.mean() < 0.95


def test_process_tracks_filters_altitude_and_fence():
    ap = get_airport("KMDW")
    n = 100
    t = np.arange(n)
    xy = np.stack([np.zeros(n), np.linspace(0.0, 20000.0, n)], -1)  # flies east far out of the fence
    alt = np.linspace(0.0, 1000.0, n)
    tr = Truth(5, 0, t, xy, alt, np.full(n, 80.0), np.full(n, math.pi / 2), alt <= 0)
    rows = process_tracks([tr], ap, rng_stream(0, "KMDW", 0, -1, STREAM_SENSOR), SensorParams())
    assert len(rows["t"]) + int(rows["removed_alt"]) + int(rows["removed_fence"]) == n
    assert (rows["Altitude"] < ap.max_alt_ft).all() and ap.inside_fence(rows["Lat"], rows["Lon"]).all()
    assert int(rows["removed_fence"]) > 0


def test_mercator_box_and_rng_streams():
    box = mercator_box({"north": 0.0, "east": 180.0, "south": 0.0, "west": -180.0})
    assert box["north"] == pytest.approx(0.0, abs=1e-6) and box["east"] == pytest.approx(math.pi * 6378137.0)
    a = rng_stream(3, "KBOS", 0, 1, 1).random(3)
    assert np.array_equal(a, rng_stream(3, "KBOS", 0, 1, 1).random(3))
    assert not np.array_equal(a, rng_stream(3, "KBOS", 0, 2, 1).random(3))


def test_earliest_window_terminates_on_rounding_edges():
    """Regression: a start exactly at a reservation's end minus the window offset must not loop forever
    ((e - a) + a rounds below e for these values; found as a hang at KBOS, 2023-06-04, seed 0)."""
    from descent_pyg.sim.locks import RunwayLocks

    locks = RunwayLocks(3)
    for start, end, agent, g in [(-258.0, -167.5, 1, 0), (-208.0, -176.3, 1, 2), (-167.0, -96.3, 2, 0),
                                 (-154.0, -132.6, 2, 1), (-131.0, -104.0, 2, 2)]:
        locks.reserve(frozenset({g}), agent, start, end)
    windows = {0: (35.0, 73.7), 1: (2.0, 92.4), 2: (51.0, 90.2)}
    start = locks.earliest_window(windows, -226.0)
    for s, e, _, g in locks.reservations:
        for k in g:
            a, b = windows[k]
            assert not (s < start + b - 1e-9 and e > start + a + 1e-9)

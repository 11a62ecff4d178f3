"""Criticality scores hand-checked on two-agent scenes (docs/format.md §5)."""

import numpy as np
import pytest

from descent_pyg.data.criticality import (
    KNOTS_TO_MPS, interactive_pair_scores, interactive_windows, score_scene, segments_intersect,
)


def _seq(xy_km: np.ndarray, speed_kt: float) -> np.ndarray:
    seq = np.zeros((len(xy_km), 9))
    seq[:, 0], seq[:, 6:8] = speed_kt, xy_km
    return seq


def test_kinematic_and_scene_scores_by_hand() -> None:
    steps = np.arange(60)
    mover = _seq(np.stack([0.02 * steps, np.zeros(60)], 1), 10.0)   # 20 m per step: never waiting after dp[0]
    parked = _seq(np.tile([5.0, 0.0], (60, 1)), 0.0)                # 5 km away, always waiting
    seq = np.stack([mover, parked])
    hold = np.array([[0.0, 0.1], [5.0, 0.6]])                       # 100 m from mover start, 600 m from parked
    out = score_scene(seq, np.ones((2, 60), bool), np.array([True, True]), np.array([0, 1]), hold)
    kin_mover = 2 * (1 / (100 + 1e-5)) + 0.1 * 10 * KNOTS_TO_MPS   # wp_L + wp_C, no acc/jerk
    kin_parked = 0.1 * (2 * 60 / (600 + 1e-5))                      # weight 0.1 (vehicle)
    np.testing.assert_allclose(out["agent"][:, 0], [kin_mover, kin_parked], rtol=1e-9)
    np.testing.assert_allclose(out["agent"][:, 1], 0.0)             # never closer than 4000 m
    crowd, kin = 1.1, kin_mover + (kin_mover + kin_parked) / 2
    np.testing.assert_allclose(out["scene"], [crowd, kin, 0.0, crowd + kin], rtol=1e-9)


def test_acceleration_runs_and_jerk() -> None:
    v_kt = np.array([0, 10, 20, 15, 5, 25], float)                  # acc runs: (+,+), (-,-), (+)
    seq = _seq(np.stack([0.05 * np.arange(6), np.zeros(6)], 1), 0.0)
    seq[:, 0] = v_kt
    out = score_scene(seq[None], np.ones((1, 6), bool), np.array([True]), np.array([0]), np.zeros((0, 2)))
    dt = 1 + 1e-5
    acc = np.diff(v_kt * KNOTS_TO_MPS) / dt
    big_a = min(max(acc[0] + acc[1], acc[4]), 70)
    big_d = min(abs(acc[2] + acc[3]), 70)
    jerk = min(max(np.gradient(acc) / dt), 10)
    expect = 0.1 * (big_a + big_d + big_a * big_d) + 0.1 * 25 * KNOTS_TO_MPS + jerk
    np.testing.assert_allclose(out["agent"][0, 0], expect, rtol=1e-9)


def test_interactive_parallel_pair_by_hand() -> None:
    x = 0.1 * np.arange(4)
    pi = np.stack([x, np.zeros(4)], 1)[None]
    pj = np.stack([x, np.full(4, 0.2)], 1)[None]                    # 200 m apart, same speed
    v = np.full((1, 4), 20.0)
    m = np.ones((1, 4), bool)
    val = interactive_pair_scores(pi, pj, v, v, m, m, np.ones(1), np.ones(1))
    speed = 20 * KNOTS_TO_MPS
    mttcp = (np.hypot(300.0, 200.0) - 300.0) / (speed + 1e-5)       # conflict point a=3, step k=0
    assert val[0] == pytest.approx(4 + 1 / (mttcp + 1e-5), rel=1e-9)  # 4 steps within 300 m
    flat = interactive_windows(pi[0], pj[0], v[0], v[0], m[0], m[0], np.zeros(4, int), np.ones(1), np.ones(1),
                               np.array([0]), 4)
    assert flat[0] == pytest.approx(val[0], rel=1e-12)


def test_interactive_skips_slow_pairs() -> None:
    pi = np.zeros((1, 4, 2))
    pj = np.full((1, 4, 2), 0.1)
    v = np.full((1, 4), 2.0)                                        # ~1 m/s each
    m = np.ones((1, 4), bool)
    assert interactive_pair_scores(pi, pj, v, v, m, m, np.ones(1), np.ones(1))[0] == 0.0


def test_crossing_segments_count_as_collisions() -> None:
    pi = np.array([[[0.0, 0.0], [1.0, 1.0]]])                       # km: crossing diagonals, 1.41 km apart
    pj = np.array([[[0.0, 1.0], [1.0, 0.0]]])
    v = np.full((1, 2), 100.0)
    m = np.ones((1, 2), bool)
    val = interactive_pair_scores(pi, pj, v, v, m, m, np.ones(1), np.full(1, 0.1))
    assert val[0] == pytest.approx(0.1 * 1)                         # one step with intersecting segments
    a0, a1 = np.array([0.0, 0.0]), np.array([1.0, 0.0])
    assert segments_intersect(a0, a1, np.array([1.0, 0.0]), np.array([2.0, 0.0]))      # touching, collinear
    assert not segments_intersect(a0, a1, np.array([0.0, 1.0]), np.array([1.0, 1.0]))  # parallel
    assert segments_intersect(a0, a1, np.array([0.5, -1.0]), np.array([0.5, 1.0]))     # proper cross


def _ref_kinematic(speed_kt, xy_km, mask, hold_km, w):
    """Plain-loop reading of §5 (kinematic), one agent."""
    t = np.flatnonzero(mask)
    v, p = speed_kt[t] * KNOTS_TO_MPS, xy_km[t]
    dt = np.diff(t) + 1e-5
    acc = np.diff(v) / dt
    if (acc >= 0).all():
        big_a, big_d = acc.max(), 0.0
    elif (acc < 0).all():
        big_a, big_d = 0.0, abs(acc.min())
    else:
        runs, cur = [], [acc[0]]
        for a_prev, a in zip(acc[:-1], acc[1:]):
            if (a < 0) == (a_prev < 0):
                cur.append(a)
            else:
                runs.append(cur)
                cur = [a]
        runs.append(cur)
        big_a = max(sum(r) for r in runs if r[0] >= 0)
        big_d = abs(min(sum(r) for r in runs if r[0] < 0))
    jerk = (np.gradient(acc) / dt).max()
    dp = np.r_[0.0, np.linalg.norm(np.diff(p, axis=0), axis=1)]
    runs, k = [], 0
    while k < len(dp):
        if dp[k] <= 0.01:
            j = k
            while j < len(dp) and dp[j] <= 0.01:
                j += 1
            dist = np.linalg.norm(hold_km - p[k], axis=1).min() * 1000 + 1e-5
            runs.append((j - k, dist))
            k = j
        else:
            k += 1
    longest = max(runs, key=lambda r: r[0])
    closest = min(runs, key=lambda r: r[1])
    wait = longest[0] / longest[1] + closest[0] / closest[1]
    a_c, d_c = np.clip(big_a, 0, 70), np.clip(big_d, 0, 70)
    return w * (np.clip(wait, 0, 20) + 0.1 * (a_c + d_c + a_c * d_c) + 0.1 * np.clip(v.max(), 0, 100)
                + np.clip(jerk, 0, 10))


def _ref_pair(pi_km, pj_km, vi_kt, vj_kt, mi, mj):
    """Plain-loop reading of §5 (interactive), one pair, weights 1."""
    s = np.flatnonzero(mi & mj)
    if len(s) < 2:
        return 0.0
    pi, pj = pi_km[s] * 1000, pj_km[s] * 1000
    vi, vj = vi_kt[s] * KNOTS_TO_MPS, vj_kt[s] * KNOTS_TO_MPS
    d = np.linalg.norm(pi - pj, axis=1)
    if (vi.mean() <= 2 and vj.mean() <= 2) or d.min() > 4000:
        return 0.0
    coll = sum(d[k] <= 300 or (k > 0 and segments_intersect(pi[k - 1], pi[k], pj[k - 1], pj[k]))
               for k in range(len(s)))
    slots = {}
    for a in range(len(s)):
        if np.linalg.norm(pj - pi[a], axis=1).min() <= 300:
            di, dj = np.linalg.norm(pi - pi[a], axis=1), np.linalg.norm(pj - pi[a], axis=1)
            t_star = min(di.argmin(), dj.argmin()) + 1
            slots[t_star - 1] = np.abs(di / (vi + 1e-5) - dj / (vj + 1e-5))[:t_star].min()
    mttcp = min(slots.values()) if slots else np.inf
    return coll + min(10, 1 / (mttcp + 1e-5))


def test_batched_functions_match_plain_loops() -> None:
    from descent_pyg.data.criticality import kinematic_scores, hold_line_distance_m
    rng = np.random.default_rng(7)
    n, L = 40, 30
    steps = rng.normal(0, 0.012, (n, L, 2))
    steps[rng.random((n, L)) < 0.3] = 0.0                             # waiting spells
    xy = rng.uniform(-0.5, 0.5, (n, 1, 2)) + np.cumsum(steps, axis=1)
    speed = np.abs(rng.normal(10, 8, (n, L)))
    mask = rng.random((n, L)) < 0.8
    mask[:, :4] = True
    hold = rng.uniform(-0.5, 0.5, (5, 2))
    w = rng.choice([1.0, 0.1, 0.2], n)
    got = kinematic_scores(speed, xy, mask, hold_line_distance_m(xy, hold), w)
    want = [_ref_kinematic(speed[k], xy[k], mask[k], hold, w[k]) for k in range(n)]
    np.testing.assert_allclose(got, want, rtol=1e-9)
    a, b = np.triu_indices(n, 1)
    got = interactive_pair_scores(xy[a], xy[b], speed[a], speed[b], mask[a], mask[b], np.ones(a.size), np.ones(a.size))
    want = [_ref_pair(xy[i], xy[j], speed[i], speed[j], mask[i], mask[j]) for i, j in zip(a, b)]
    np.testing.assert_allclose(got, want, rtol=1e-9)
    assert np.count_nonzero(got) > 100

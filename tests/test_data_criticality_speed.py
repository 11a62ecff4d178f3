"""The fast banded ``_mttcp`` / ``interactive_windows`` give exactly the outputs of the earlier per-window code.

``_reference_mttcp`` and ``_reference_interactive_windows`` below are REFERENCE IMPLEMENTATIONS, copied
verbatim from ``descent_pyg/data/criticality.py`` before it was made banded; they are used only by this test.
"""

from pathlib import Path

import numpy as np
import pytest

from descent_pyg.data import criticality as crit
from descent_pyg.data.criticality import (
    CLIP_TTCP, CLOSE_M, EPS, FAR_M, KM, KNOTS_TO_MPS, SLOW_MPS, _sliding, _wsum, segments_intersect,
)


# ---- REFERENCE IMPLEMENTATION (pre-optimisation copy; test use only) -------------------------------------
PAIR_CHUNK = 256


def _reference_mttcp(pi: np.ndarray, pj: np.ndarray, vi: np.ndarray, vj: np.ndarray, m: np.ndarray) -> np.ndarray:
    p, n = m.shape
    out = np.full(p, np.inf)
    steps = np.arange(n)
    xi, yi = np.ascontiguousarray(pi[..., 0]), np.ascontiguousarray(pi[..., 1])
    xj, yj = np.ascontiguousarray(pj[..., 0]), np.ascontiguousarray(pj[..., 1])
    for lo in range(0, p, PAIR_CHUNK):
        sl = slice(lo, lo + PAIR_CHUNK)
        mm = m[sl]
        both = mm[:, :, None] & mm[:, None, :]  # [C, a, k]
        dj2 = (xi[sl, :, None] - xj[sl, None, :]) ** 2 + (yi[sl, :, None] - yj[sl, None, :]) ** 2
        rows, a = np.nonzero(mm & ((dj2 <= CLOSE_M ** 2) & both).any(2))  # conflict points, row-major
        if rows.size == 0:
            continue
        c = lo + rows
        ok = both[rows, a]  # [R, k]
        dj = np.hypot(xj[c] - xi[c, a][:, None], yj[c] - yi[c, a][:, None])
        di = np.hypot(xi[c] - xi[c, a][:, None], yi[c] - yi[c, a][:, None])
        g_star = np.minimum(np.where(ok, di, np.inf).argmin(1), np.where(ok, dj, np.inf).argmin(1))
        ttcp = np.abs(di / (vi[c] + EPS) - dj / (vj[c] + EPS))
        val = np.where(ok & (steps[None, :] <= g_star[:, None]), ttcp, np.inf).min(1)  # [R]
        order = np.lexsort((a, g_star, rows))
        last = np.r_[(rows[order][1:] != rows[order][:-1]) | (g_star[order][1:] != g_star[order][:-1]), True]
        eff = order[last]
        np.minimum.at(out, c[eff], val[eff])
    return out


def _reference_interactive_windows(xy_i_km, xy_j_km, v_i_kt, v_j_kt, mask_i, mask_j, seg_start, w_i, w_j,
                                   start, seq_len):
    m = mask_i & mask_j
    k = np.arange(m.size)
    pi, pj = np.where(m[:, None], xy_i_km * KM, 0.0), np.where(m[:, None], xy_j_km * KM, 0.0)
    vi, vj = np.where(m, v_i_kt * KNOTS_TO_MPS, 0.0), np.where(m, v_j_kt * KNOTS_TO_MPS, 0.0)
    d_same = np.where(m, np.hypot(pi[:, 0] - pj[:, 0], pi[:, 1] - pj[:, 1]), np.inf)
    prev = np.r_[-1, np.maximum.accumulate(np.where(m, k, -1))[:-1]]
    prev = np.where(prev >= seg_start, prev, -1)
    g = np.maximum(prev, 0)
    inter = (prev >= 0) & segments_intersect(pi[g], pi, pj[g], pj)
    close = d_same <= CLOSE_M
    end = start + seq_len
    ns = _wsum(m, start, end)
    coll = _wsum(m & (close | inter), start, end)
    first = np.minimum.accumulate(np.where(m, k, m.size - 1)[::-1])[::-1][start]
    coll -= (first < end) & m[first] & inter[first] & ~close[first]
    with np.errstate(invalid="ignore", divide="ignore"):
        slow = (_wsum(vi, start, end) / ns <= SLOW_MPS) & (_wsum(vj, start, end) / ns <= SLOW_MPS)
    keep = (ns >= 2) & ~slow & (_sliding(d_same, seq_len, start, "min") <= FAR_M)
    gap = np.zeros((start.size, 2))
    for c in range(2):
        lo_i, hi_i = (_sliding(np.where(m, pi[:, c], inf), seq_len, start, fn) for inf, fn in ((np.inf, "min"), (-np.inf, "max")))
        lo_j, hi_j = (_sliding(np.where(m, pj[:, c], inf), seq_len, start, fn) for inf, fn in ((np.inf, "min"), (-np.inf, "max")))
        gap[:, c] = np.maximum(0.0, np.maximum(lo_j - hi_i, lo_i - hi_j))
    near = np.flatnonzero(keep & (np.hypot(gap[:, 0], gap[:, 1]) <= CLOSE_M))
    mttcp = np.full(start.size, np.inf)
    if near.size:
        t = start[near, None] + np.arange(seq_len)[None, :]
        mttcp[near] = _reference_mttcp(pi[t], pj[t], vi[t], vj[t], m[t])
    return np.where(keep, w_i * w_j * (coll + np.minimum(CLIP_TTCP, 1.0 / (mttcp + EPS))), 0.0)
# ---- END REFERENCE IMPLEMENTATION --------------------------------------------------------------------------


def _flat_pairs(rng: np.random.Generator, n_seg: int, seq_len: int, grid_km: float) -> tuple:
    """Pair tracks laid end to end (as the scene index does), with grid-snapped positions (exact distance ties),
    parked spells (zero steps), mask gaps and slow stretches. Returns the interactive_windows arguments."""
    lens = rng.integers(seq_len, 3 * seq_len, n_seg)
    f = int(lens.sum())
    seg_start = np.repeat(np.r_[0, np.cumsum(lens)[:-1]], lens)
    tracks = []
    for _ in range(2):
        steps = rng.choice([-1, 0, 0, 1, 2], (f, 2)) * grid_km
        steps[rng.random(f) < 0.3] = 0.0  # parked steps
        xy = np.cumsum(steps, 0)
        xy -= np.repeat(xy[seg_start[np.r_[0, np.cumsum(lens)[:-1]]]], lens, 0)  # each segment starts at 0
        xy += np.repeat(rng.integers(-6, 7, (n_seg, 2)) * grid_km, lens, 0)
        tracks.append(np.round(xy / grid_km) * grid_km)
    v_i, v_j = (np.abs(rng.normal(6, 6, f)) * rng.choice([0.0, 1.0], f, p=[0.2, 0.8]) for _ in range(2))
    mask_i, mask_j = rng.random(f) < 0.85, rng.random(f) < 0.85
    starts = np.concatenate([np.arange(lo, lo + n - seq_len + 1, rng.integers(1, 4))
                             for lo, n in zip(np.r_[0, np.cumsum(lens)[:-1]], lens)])
    w = np.ones(starts.size)  # unit weights: a window value is fractional exactly when it has an mttcp term
    return tracks[0], tracks[1], v_i, v_j, mask_i, mask_j, seg_start, w, w, starts, seq_len


@pytest.mark.parametrize("seq_len,grid_km,seed", [(60, 0.05, 0), (60, 0.02, 1), (7, 0.1, 2), (2, 0.1, 3)])
def test_interactive_windows_equal_reference_on_random_tracks(seq_len: int, grid_km: float, seed: int) -> None:
    args = _flat_pairs(np.random.default_rng(seed), 60, seq_len, grid_km)
    got, want = crit.interactive_windows(*args), _reference_interactive_windows(*args)
    assert np.array_equal(got, want)
    assert np.count_nonzero(want > np.floor(want) + 1e-9) >= 5  # windows whose value has an mttcp term


@pytest.mark.parametrize("seq_len,grid_km,seed", [(60, 0.05, 4), (5, 0.1, 5)])
def test_mttcp_equal_reference_on_all_windows(seq_len: int, grid_km: float, seed: int) -> None:
    xi_, xj_, vi_, vj_, mi, mj, _, _, _, starts, n = _flat_pairs(np.random.default_rng(seed), 40, seq_len, grid_km)
    m = mi & mj
    pi, pj = np.where(m[:, None], xi_ * KM, 0.0), np.where(m[:, None], xj_ * KM, 0.0)
    vi, vj = np.where(m, vi_ * KNOTS_TO_MPS, 0.0), np.where(m, vj_ * KNOTS_TO_MPS, 0.0)
    starts = np.r_[starts, starts[::7]]  # repeated windows too
    t = starts[:, None] + np.arange(n)[None, :]
    want = _reference_mttcp(pi[t], pj[t], vi[t], vj[t], m[t])
    got = crit._mttcp(pi[:, 0], pi[:, 1], pj[:, 0], pj[:, 1], vi, vj, m, starts, n)
    assert np.array_equal(got, want)
    assert np.isfinite(want).sum() >= 20 and np.isinf(want).sum() > 0


def test_pair_scores_equal_reference_parked_next_to_mover() -> None:
    """A parked agent 100 m from a taxiing one: every parked step is a conflict point with the same t*."""
    n = 60
    mover = np.stack([0.01 * np.arange(n) - 0.3, np.zeros(n)], 1)
    parked = np.tile([0.0, 0.1], (n, 1))
    m = np.ones(n, bool)
    m[[5, 17]] = False
    args = (parked, mover, np.zeros(n), np.full(n, 20.0), m, np.ones(n, bool), np.zeros(n, int),
            np.ones(1), np.ones(1), np.array([0]), n)
    got, want = crit.interactive_windows(*args), _reference_interactive_windows(*args)
    assert np.array_equal(got, want) and want[0] > 0


@pytest.fixture(scope="module")
def real_inputs(sim_root_4days: Path) -> tuple:
    """The interactive_windows arguments of one simulated KMDW hour-file, captured from the real index build."""
    from descent_pyg.core.config import SceneConfig
    from descent_pyg.data import scene_index
    from descent_pyg.data.amelia_csv import airport_limits, read_track_file

    path = sorted((sim_root_4days / "raw_trajectories" / "kmdw").glob("*.csv"))[0]
    tf = read_track_file(path, airport_limits(sim_root_4days, "KMDW"))
    calls, fast = [], crit.interactive_windows

    def capture(*args):
        calls.append(args)
        return fast(*args)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(scene_index.crit, "interactive_windows", capture)
        out = scene_index.index_file(tf, SceneConfig(), np.zeros((0, 2)))
        assert len(calls) == 1 and out["start"].size > 100
        mp.setattr(scene_index.crit, "interactive_windows", _reference_interactive_windows)
        ref = scene_index.index_file(tf, SceneConfig(), np.zeros((0, 2)))
    for key in ("agent_scores", "scene_scores"):
        assert np.array_equal(out[key], ref[key]), key  # the whole index, reference vs banded
    return calls[0], out


def test_real_file_scores_equal_reference(real_inputs: tuple) -> None:
    args, out = real_inputs
    got, want = crit.interactive_windows(*args), _reference_interactive_windows(*args)
    assert np.array_equal(got, want)
    ones = np.ones(args[-2].size)
    unit = _reference_interactive_windows(*args[:7], ones, ones, *args[9:])
    assert np.count_nonzero(unit > np.floor(unit) + 1e-9) > 100  # many windows with an mttcp term
    assert np.count_nonzero(out["agent_scores"][:, 1]) > 100


def test_real_file_mttcp_equal_reference_on_sampled_windows(real_inputs: tuple) -> None:
    xy_i, xy_j, v_i, v_j, mask_i, mask_j, _, _, _, start, n = real_inputs[0]
    m = mask_i & mask_j
    pi, pj = np.where(m[:, None], xy_i * KM, 0.0), np.where(m[:, None], xy_j * KM, 0.0)
    vi, vj = np.where(m, v_i * KNOTS_TO_MPS, 0.0), np.where(m, v_j * KNOTS_TO_MPS, 0.0)
    starts = start[:: max(1, start.size // 3000)]  # beyond the near-window filter: also far and slow windows
    t = starts[:, None] + np.arange(n)[None, :]
    got = crit._mttcp(pi[:, 0], pi[:, 1], pj[:, 0], pj[:, 1], vi, vj, m, starts, n)
    assert np.array_equal(got, _reference_mttcp(pi[t], pj[t], vi[t], vj[t], m[t]))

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

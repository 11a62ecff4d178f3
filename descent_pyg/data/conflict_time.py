"""Minimum time to conflict point (mttcp) of agent pairs over many overlapping windows (docs/format.md §5).

Banded evaluation: windows overlap by L-1 steps, so every step of a pair's flat track gets one band of
partner steps ``|k - a| < L``; the conflict test, the first-argmin of the distances and the ttcp minimum
for all windows holding that step are derived from that band (float64, bitwise equal to the per-window
``[L, L]`` evaluation; ``tests/test_data_criticality_speed.py`` keeps the reference).
"""

from __future__ import annotations

from typing import Tuple

import numpy as np

EPS = 1e-5
CLOSE_M = 300.0
BAND_CHUNK = 4096


def _window_first_argmin(dd: np.ndarray, n: int) -> np.ndarray:
    """First argmin (band index) of ``dd[:, q : q + n]`` for every ``q < n``. ``[C, 2n-1] -> [C, n]``.

    Each window is a suffix of the first ``n`` band columns joined to a prefix of the last ``n - 1``;
    ties go to the earlier index, as with ``argmin``.
    """
    j = np.arange(n)
    b0, b1 = dd[:, :n], dd[:, n:]
    suf = np.minimum.accumulate(b0[:, ::-1], axis=1)[:, ::-1]  # suf[q] = min b0[q:]
    rec = b0 <= np.concatenate([suf[:, 1:], np.full((dd.shape[0], 1), np.inf)], axis=1)
    suf_idx = np.minimum.accumulate(np.where(rec, j, n)[:, ::-1], axis=1)[:, ::-1]
    pre = np.minimum.accumulate(b1, axis=1)  # pre[p] = min b1[:p + 1]
    pre_prev = np.concatenate([np.full((dd.shape[0], 1), np.inf), pre[:, :-1]], axis=1)
    pre_idx = np.maximum.accumulate(np.where(b1 < pre_prev, j[:-1], -1), axis=1)
    pre = np.concatenate([np.full((dd.shape[0], 1), np.inf), pre], axis=1)  # window q holds b1[:q]
    pre_idx = np.concatenate([np.full((dd.shape[0], 1), -1), pre_idx], axis=1)
    return np.where(suf <= pre, suf_idx, n + pre_idx)


def _range_min(b: np.ndarray, row: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``min(b[row, lo : hi + 1])`` for many queries (``lo <= hi``), from a sparse table. ``[C, n], [Q] -> [Q]``."""
    n = b.shape[1]
    levels = int(np.log2(n)) + 1
    table = np.empty((levels,) + b.shape, dtype=b.dtype)
    table[0] = b
    for lvl in range(1, levels):
        h = 2 ** (lvl - 1)
        table[lvl, :, :n - h] = np.minimum(table[lvl - 1, :, :n - h], table[lvl - 1, :, h:])
        table[lvl, :, n - h:] = table[lvl - 1, :, n - h:]  # never queried (range would leave the row)
    level = np.floor(np.log2(hi - lo + 1)).astype(np.int64)
    return np.minimum(table[level, row, lo], table[level, row, hi - (1 << level) + 1])


def _band_entries(xi: np.ndarray, yi: np.ndarray, xj: np.ndarray, yj: np.ndarray, vi: np.ndarray, vj: np.ndarray,
                  m: np.ndarray, a: np.ndarray, win_id: np.ndarray, n: int) -> Tuple[np.ndarray, ...]:
    """Conflict points ``a`` against every window holding them, from one band ``|k - a| < n`` per point.

    Band column ``q + j`` of row ``a`` is step ``a - n + 1 + q + j``; window ``q`` (start ``a - n + 1 + q``)
    covers columns ``q .. q + n - 1``. Returns per (conflict point, window) entry: window id, slot
    ``t* - 1`` within the window, the point and ``min ttcp`` over the first ``t*`` steps.
    """
    q = np.arange(n)
    kk = np.clip(a[:, None] + np.arange(-(n - 1), n)[None, :], 0, m.size - 1)  # [C, 2n-1]
    ok = m[kk]
    xa, ya = xi[a][:, None], yi[a][:, None]
    dj2 = (xa - xj[kk]) ** 2 + (ya - yj[kk]) ** 2  # same expression as the per-window test
    close = ok & (dj2 <= CLOSE_M ** 2)
    near0 = np.logical_or.accumulate(close[:, n - 1::-1], axis=1)[:, ::-1]  # any close in columns q .. n-1
    near1 = np.logical_or.accumulate(close[:, n:], axis=1)  # any close in columns n .. n + q - 1
    conflict = near0 | np.concatenate([np.zeros((a.size, 1), bool), near1], axis=1)
    wid = win_id[a[:, None] + q[None, :]]  # [C, n] window id, -1 where not a scored window
    rows, qs = np.nonzero(conflict & (wid >= 0))
    if rows.size == 0:
        return (np.zeros(0, np.int64),) * 3 + (np.zeros(0),)
    first = np.r_[True, rows[1:] != rows[:-1]]  # rows come sorted from nonzero
    keep, r = rows[first], np.cumsum(first) - 1
    kk, ok, a_r = kk[keep], ok[keep], a[keep]
    xa, ya = xa[keep], ya[keep]
    dj = np.hypot(xj[kk] - xa, yj[kk] - ya)
    kk0, ok0 = kk[:, :n], ok[:, :n]  # t* - 1 <= the cp's own column n - 1: only these steps enter ttcp
    di = np.hypot(xi[kk0] - xa, yi[kk0] - ya)
    ttcp = np.where(ok0, np.abs(di / (vi[kk0] + EPS) - dj[:, :n] / (vj[kk0] + EPS)), np.inf)
    zero = np.where(ok0 & (di == 0.0), q, n)  # argmin d_i: first step at cp (cp itself counts)
    arg_i = np.minimum.accumulate(zero[:, ::-1], axis=1)[:, ::-1]
    g = np.minimum(arg_i, _window_first_argmin(np.where(ok, dj, np.inf), n))  # [C', n] column of t* - 1
    g = g[r, qs]
    return wid[rows, qs], g - qs, a_r[r], _range_min(ttcp, r, qs, g)


def _mttcp(xi: np.ndarray, yi: np.ndarray, xj: np.ndarray, yj: np.ndarray, vi: np.ndarray, vj: np.ndarray,
           m: np.ndarray, starts: np.ndarray, n: int) -> np.ndarray:
    """Minimum time to conflict point of windows ``[s, s + n)`` of flat pair tracks (``inf`` without one).

    Distances are computed once per step pair with ``|k - a| < n`` (windows overlap by ``n - 1`` steps)
    instead of once per window; the values are those of the per-window reading of §5.

    Shapes:
        x*, y* ``[F]`` m (0 off the shared mask), v* ``[F]`` m/s, m ``[F]``, starts ``[W]`` -> ``[W]``.
    """
    uniq, inv = np.unique(starts, return_inverse=True)
    win_id = np.full(m.size + n, -1, dtype=np.int64)
    win_id[uniq + n - 1] = np.arange(uniq.size)  # indexed by a + q = start + n - 1
    cover = np.cumsum(np.bincount(uniq, minlength=m.size + n) - np.bincount(uniq + n, minlength=m.size + n))
    points = np.flatnonzero(m & (cover[:m.size] > 0))
    parts = [_band_entries(xi, yi, xj, yj, vi, vj, m, points[lo:lo + BAND_CHUNK], win_id, n)
             for lo in range(0, points.size, BAND_CHUNK)]
    out = np.full(uniq.size, np.inf)
    if parts:
        wid, slot, a, val = (np.concatenate(x) for x in zip(*parts))
        key = wid * n + slot
        last = np.full(uniq.size * n, -1, dtype=np.int64)
        np.maximum.at(last, key, a)  # later conflict points with the same t* overwrite the slot
        sel = a == last[key]
        np.minimum.at(out, wid[sel], val[sel])
    return out[inv]

"""Amelia criticality scores (docs/format.md §5), vectorised over many agent-windows at once.

Inputs follow Amelia's units: positions x/y in km, Speed in knots (converted with
:data:`KNOTS_TO_MPS`), hold lines ``[M, 2]`` km. Per agent: kinematic ``s_kin`` (valid agents only),
interactive ``s_int`` (summed over pairs of valid agents), critical ``s_kin + s_int``. Per scene:
crowdedness ``C = sum W``, ``K = max + mean`` of ``s_kin`` over valid agents, ``I = max + mean`` of
``s_int`` over all agents, critical ``C + K + I``.

Choices where the reference is ambiguous (documented, tested): ties pick the first run / conflict point;
pair mean speeds and the 4000 m test use the pair's shared ``[ORG]`` steps; a step counts once as a
collision when it is within 300 m *or* its step segments intersect (segments join consecutive shared
steps; touching and collinear overlap count, as with shapely's ``intersects``); with no hold lines the
waiting terms are 0.
"""

from __future__ import annotations

from pathlib import Path
import logging
from typing import Any, Dict, Optional, Tuple

import numpy as np

from descent_pyg.core.keys import AMELIA_TYPE_WEIGHT, KNOTS_TO_MPS
from descent_pyg.data.conflict_time import CLOSE_M, EPS, _mttcp

log = logging.getLogger(__name__)

KM = 1000.0
WAIT_STEP_KM = 0.01
FAR_M = 4000.0
HOLD_BLOCK = 1 << 20  # point-hold line pairs per block of the hold-line distance
SLOW_MPS = 2.0
CLIP_WAIT, CLIP_ACC, CLIP_SPEED, CLIP_JERK, CLIP_TTCP = 20.0, 70.0, 100.0, 10.0, 10.0
KIN_SCALE = 0.1
DEFAULT_TYPE_WEIGHT = 1.0
SCORES_VERSION = 2  # bump when scores change, so saved scene indexes are rebuilt
SCENE_SCORE_NAMES = ("crowdedness", "kinematic", "interactive", "critical")
AGENT_SCORE_NAMES = ("kinematic", "interactive", "critical")


def type_weight(types: np.ndarray) -> np.ndarray:
    """Amelia type weights (aircraft 1.0, vehicle 0.1, unknown 0.2, other 1.0). Shapes: ``[N] -> [N]``."""
    types = np.asarray(types, dtype=np.int64)
    out = np.full(types.shape, DEFAULT_TYPE_WEIGHT)
    for code, w in AMELIA_TYPE_WEIGHT.items():
        out[types == code] = w
    return out


def hold_line_distance_m(xy_km: np.ndarray, hold_lines_km: np.ndarray) -> np.ndarray:
    """Distance (m) of each point to the nearest hold line; ``inf`` without hold lines. ``[..., 2] -> [...]``."""
    hold = np.asarray(hold_lines_km, dtype=np.float64).reshape(-1, 2)
    flat = xy_km.reshape(-1, 2)
    out = np.full(flat.shape[0], np.inf)
    ok = np.flatnonzero(np.isfinite(flat).all(1))
    if hold.shape[0] and ok.size:
        hx, hy = hold[:, 0] * KM, hold[:, 1] * KM
        step = max(1, HOLD_BLOCK // hold.shape[0])
        for lo in range(0, ok.size, step):
            rows = ok[lo:lo + step]
            dx = flat[rows, 0, None] * KM - hx  # [B, M]
            dy = flat[rows, 1, None] * KM - hy
            out[rows] = np.sqrt((dx * dx + dy * dy).min(axis=1))
    return out.reshape(xy_km.shape[:-1])


def stored_hold_lines_km(pkl_path: Path) -> Optional[np.ndarray]:
    """The hold lines the reference scores against: ``hold_lines[:, 2:4]`` of a ``semantic_graph.pkl``.

    AmeliaScenes' ``SceneProcessor.__init__`` takes these float32 x/y (km) as stored; the airfield's
    hold-line nodes are the same points re-projected in float64 (up to 1e-4 m apart, which moves
    waiting scores near a hold line by about 1e-6 relative). ``None`` when the pickle stores none.
    Shapes: ``-> [M, 2]`` float64 km.
    """
    from descent_pyg.maps.amelia_pkl import read_semantic_graph

    hold = np.asarray(read_semantic_graph(pkl_path).get("hold_lines", np.zeros((0, 6))))
    if hold.ndim != 2 or hold.shape[0] == 0 or hold.shape[1] < 4:
        return None
    return hold[:, 2:4].astype(np.float64)


def _compact(mask: np.ndarray, *arrays: np.ndarray) -> Tuple[np.ndarray, ...]:
    """Move mask-True steps to the front (order kept); returns step indices, count and the arrays."""
    order = np.argsort(~mask, axis=1, kind="stable")
    out = [np.take_along_axis(a, order.reshape(order.shape + (1,) * (a.ndim - 2)), axis=1) for a in arrays]
    return (order, mask.sum(1)) + tuple(out)


def _acc_dec(acc: np.ndarray, ok: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Amelia's max acceleration A and max deceleration D from run sums. ``[P, L] -> [P], [P]``."""
    p, n = acc.shape
    k = np.arange(n)
    neg = acc < 0
    all_pos = ~(neg & ok).any(1)
    all_neg = ~(~neg & ok).any(1)
    a0 = np.where(ok, acc, 0.0)
    brk = np.zeros_like(ok)
    brk[:, 0] = True
    brk[:, 1:] = neg[:, 1:] != neg[:, :-1]
    start = np.maximum.accumulate(np.where(brk, k, 0), axis=1)
    cs = np.cumsum(a0, axis=1)
    before = np.where(start > 0, np.take_along_axis(cs, np.maximum(start - 1, 0), axis=1), 0.0)
    run_sum = cs - before
    end = ok.copy()
    end[:, :-1] &= brk[:, 1:] | ~ok[:, 1:]
    a_runs = np.where(end & ~neg, run_sum, -np.inf).max(1)
    d_runs = np.where(end & neg, run_sum, np.inf).min(1)
    a_max = np.where(ok, acc, -np.inf).max(1)
    a_min = np.where(ok, acc, np.inf).min(1)
    big_a = np.where(all_pos, a_max, np.where(all_neg, 0.0, a_runs))
    big_d = np.where(all_pos, 0.0, np.where(all_neg, np.abs(a_min), np.abs(d_runs)))
    return np.nan_to_num(big_a, neginf=0.0), np.nan_to_num(big_d, posinf=0.0)


def _jerk_max(acc: np.ndarray, dt: np.ndarray, n_acc: np.ndarray) -> np.ndarray:
    """Signed max of ``np.gradient(acc) / dt`` over each row's first ``n_acc`` entries. ``-> [P]``."""
    p, n = acc.shape
    k = np.arange(n)[None, :]
    nxt = np.take_along_axis(acc, np.minimum(k + 1, n - 1).repeat(p, 0), axis=1)
    prv = np.take_along_axis(acc, np.maximum(k - 1, 0).repeat(p, 0), axis=1)
    last = n_acc[:, None] - 1
    grad = np.where(k == 0, nxt - acc, np.where(k == last, acc - prv, (nxt - prv) / 2.0))
    jerk = np.where(k < n_acc[:, None], grad / dt, -np.inf).max(1)
    return np.where(n_acc >= 2, jerk, 0.0)


def _waiting(xy_km: np.ndarray, hold_m: np.ndarray, count: np.ndarray) -> np.ndarray:
    """``wp_L + wp_C`` from the waiting runs (step <= 10 m) of compacted tracks. ``-> [P]``."""
    p, n = hold_m.shape
    k = np.arange(n)[None, :]
    dp = np.zeros((p, n))
    dp[:, 1:] = np.linalg.norm(xy_km[:, 1:] - xy_km[:, :-1], axis=-1)
    wait = (dp <= WAIT_STEP_KM) & (k < count[:, None])
    start = wait.copy()
    start[:, 1:] &= ~wait[:, :-1]
    nxt = np.minimum.accumulate(np.where(wait, n, k)[:, ::-1], axis=1)[:, ::-1]
    rows, ks = np.nonzero(start)
    length = nxt[rows, ks] - ks
    wp = length / (hold_m[rows, ks] + EPS)
    longest = np.lexsort((ks, -length, rows))
    closest = np.lexsort((ks, hold_m[rows, ks], rows))
    out = np.zeros(p)
    for order in (longest, closest):
        pick = order[np.r_[True, rows[order][1:] != rows[order][:-1]]]  # first run of each row
        out[rows[pick]] += wp[pick]
    return out


def kinematic_scores(speed_kt: np.ndarray, xy_km: np.ndarray, mask: np.ndarray, hold_m: np.ndarray,
                     weight: np.ndarray) -> np.ndarray:
    """Per agent-window kinematic score ``s_kin`` (only mask-True steps are used).

    Shapes:
        speed_kt ``[P, L]``, xy_km ``[P, L, 2]``, mask ``[P, L]``, hold_m ``[P, L]`` (distance of each step
        to the nearest hold line, m), weight ``[P]`` -> ``[P]``.
    """
    if speed_kt.shape[0] == 0:
        return np.zeros(0)
    t, count, v, xy, hold = _compact(mask, speed_kt * KNOTS_TO_MPS, xy_km, hold_m)
    n = v.shape[1]
    k = np.arange(n)[None, :]
    speed_max = np.where(k < count[:, None], v, -np.inf).max(1)
    dt = (t[:, 1:] - t[:, :-1]) + EPS
    acc = (v[:, 1:] - v[:, :-1]) / dt
    n_acc = np.maximum(count - 1, 0)
    ok = k[:, :-1] < n_acc[:, None]
    big_a, big_d = _acc_dec(acc, ok)
    jerk = _jerk_max(acc, dt, n_acc)
    a_c, d_c = np.clip(big_a, 0, CLIP_ACC), np.clip(big_d, 0, CLIP_ACC)
    total = (np.clip(_waiting(xy, hold, count), 0, CLIP_WAIT) + KIN_SCALE * (a_c + d_c + a_c * d_c)
             + KIN_SCALE * np.clip(speed_max, 0, CLIP_SPEED) + np.clip(jerk, 0, CLIP_JERK))
    return weight * np.where(count > 0, total, 0.0)


def _cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (a[..., 0] - o[..., 0]) * (b[..., 1] - o[..., 1]) - (a[..., 1] - o[..., 1]) * (b[..., 0] - o[..., 0])


def _on_segment(p: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """``r`` (collinear with p-q) lies within the box of p-q."""
    return ((np.minimum(p[..., 0], q[..., 0]) <= r[..., 0]) & (r[..., 0] <= np.maximum(p[..., 0], q[..., 0]))
            & (np.minimum(p[..., 1], q[..., 1]) <= r[..., 1]) & (r[..., 1] <= np.maximum(p[..., 1], q[..., 1])))


def segments_intersect(a0: np.ndarray, a1: np.ndarray, b0: np.ndarray, b1: np.ndarray) -> np.ndarray:
    """Closed segments a0-a1 and b0-b1 intersect (touching and collinear overlap count). ``[..., 2] -> [...]``."""
    d1, d2 = _cross(b0, b1, a0), _cross(b0, b1, a1)
    d3, d4 = _cross(a0, a1, b0), _cross(a0, a1, b1)
    proper = (np.sign(d1) * np.sign(d2) < 0) & (np.sign(d3) * np.sign(d4) < 0)
    touch = ((d1 == 0) & _on_segment(b0, b1, a0)) | ((d2 == 0) & _on_segment(b0, b1, a1)) \
        | ((d3 == 0) & _on_segment(a0, a1, b0)) | ((d4 == 0) & _on_segment(a0, a1, b1))
    return proper | touch


def interactive_pair_scores(xy_i_km: np.ndarray, xy_j_km: np.ndarray, v_i_kt: np.ndarray, v_j_kt: np.ndarray,
                            mask_i: np.ndarray, mask_j: np.ndarray, w_i: np.ndarray, w_j: np.ndarray) -> np.ndarray:
    """Per pair value ``W_i W_j (collisions + min(10, 1/(mttcp + eps)))``, 0 for skipped pairs.

    Shapes:
        xy_*_km ``[P, L, 2]``, v_*_kt ``[P, L]``, mask_* ``[P, L]``, w_* ``[P]`` -> ``[P]``.
    """
    p, n = mask_i.shape
    start = np.arange(p) * n
    return interactive_windows(xy_i_km.reshape(-1, 2), xy_j_km.reshape(-1, 2), v_i_kt.ravel(), v_j_kt.ravel(),
                               mask_i.ravel(), mask_j.ravel(), np.repeat(start, n), w_i, w_j, start, n)


def _wsum(a: np.ndarray, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """``a[start:end].sum()`` for many windows of a flat array. ``[F] -> [P]``."""
    cum = np.r_[0.0, np.cumsum(a, dtype=np.float64)]
    return cum[end] - cum[start]


def _sliding(a: np.ndarray, n: int, s: np.ndarray, fn: str) -> np.ndarray:
    """min/max of ``a[s : s + n]`` for each window start ``s`` (steps past the end count as +-inf). ``[F] -> [P]``.

    One O(F) pass (van Herk / Gil-Werman): ``a`` is cut into blocks of ``n``; a window ending in the next
    block is the running min/max from ``s`` to its block's end, combined with the one from that next block's
    start to ``s + n - 1``.
    """
    op, fill = (np.minimum, np.inf) if fn == "min" else (np.maximum, -np.inf)
    blocks = -(-(a.size + n) // n)
    pad = np.full(blocks * n, fill)
    pad[: a.size] = a
    grid = pad.reshape(blocks, n)
    ahead = op.accumulate(grid, axis=1).ravel()  # block start .. i
    behind = op.accumulate(grid[:, ::-1], axis=1)[:, ::-1].ravel()  # i .. block end
    return op(behind[s], ahead[s + n - 1])


def interactive_windows(xy_i_km: np.ndarray, xy_j_km: np.ndarray, v_i_kt: np.ndarray, v_j_kt: np.ndarray,
                        mask_i: np.ndarray, mask_j: np.ndarray, seg_start: np.ndarray, w_i: np.ndarray,
                        w_j: np.ndarray, start: np.ndarray, seq_len: int) -> np.ndarray:
    """:func:`interactive_pair_scores` for many windows of agent pairs, from whole overlapping tracks.

    The tracks of each agent pair are laid end to end in flat arrays (one segment per pair, covering the
    windows used). Step terms are computed once per step; window values come from cumulative sums and
    sliding min/max filters; only windows that can hold a conflict point get the banded
    :func:`_mttcp`.

    Shapes:
        xy_* ``[F, 2]`` km, v_* ``[F]`` kt, mask_* ``[F]``, seg_start ``[F]`` (flat index where the step's
        pair segment begins); w_*, start (flat index of each window's first step) ``[P]`` -> ``[P]``.
    """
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
    coll -= (first < end) & m[first] & inter[first] & ~close[first]  # its previous step is outside the window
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
        mttcp[near] = _mttcp(pi[:, 0], pi[:, 1], pj[:, 0], pj[:, 1], vi, vj, m, start[near], seq_len)
    return np.where(keep, w_i * w_j * (coll + np.minimum(CLIP_TTCP, 1.0 / (mttcp + EPS))), 0.0)


def scene_scores(weight: np.ndarray, s_kin: np.ndarray, s_int: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """``[C, K, I, critical]`` of one scene. Shapes: ``[N]`` each -> ``[4]``."""
    crowd = float(weight.sum())
    kin = float(s_kin[valid].max() + s_kin[valid].mean()) if valid.any() else 0.0
    inter = float(s_int.max() + s_int.mean()) if s_int.size else 0.0
    return np.array([crowd, kin, inter, crowd + kin + inter])


def scene_scores_csr(ptr: np.ndarray, weight: np.ndarray, s_kin: np.ndarray, s_int: np.ndarray,
                     valid: np.ndarray) -> np.ndarray:
    """:func:`scene_scores` for many scenes stored as CSR (every scene non-empty). ``[S+1], [E]... -> [S, 4]``."""
    if ptr.size < 2:
        return np.zeros((0, 4))
    lo = ptr[:-1]
    crowd = np.add.reduceat(weight, lo)
    n_valid = np.add.reduceat(valid.astype(np.float64), lo)
    kin_max = np.maximum.reduceat(np.where(valid, s_kin, -np.inf), lo)
    kin = np.where(n_valid > 0, kin_max + np.add.reduceat(np.where(valid, s_kin, 0.0), lo) / np.maximum(n_valid, 1), 0.0)
    inter = np.maximum.reduceat(s_int, lo) + np.add.reduceat(s_int, lo) / np.diff(ptr)
    return np.stack([crowd, kin, inter, crowd + kin + inter], axis=1)


def score_scene(seq: np.ndarray, mask: np.ndarray, valid: np.ndarray, types: np.ndarray,
                hold_lines_km: np.ndarray) -> Dict[str, np.ndarray]:
    """All scores of one scene (reference-style entry point; the index uses the batched functions).

    Shapes:
        seq ``[N, L, 9]`` (SEQ order, x/y km), mask ``[N, L]``, valid ``[N]``, types ``[N]``, hold ``[M, 2]``.
        Returns ``agent [N, 3]`` (kinematic, interactive, critical) and ``scene [4]``.
    """
    n = seq.shape[0]
    w = type_weight(types)
    xy, speed = seq[..., 6:8], seq[..., 0]
    s_kin = np.zeros(n)
    vi = np.flatnonzero(valid)
    s_kin[vi] = kinematic_scores(speed[vi], xy[vi], mask[vi], hold_line_distance_m(xy[vi], hold_lines_km), w[vi])
    iu, ju = np.triu_indices(len(vi), 1)
    a, b = vi[iu], vi[ju]
    pair = interactive_pair_scores(xy[a], xy[b], speed[a], speed[b], mask[a], mask[b], w[a], w[b])
    s_int = np.bincount(a, pair, minlength=n) + np.bincount(b, pair, minlength=n)
    agent = np.stack([s_kin, s_int, s_kin + s_int], axis=1)
    return {"agent": agent, "scene": scene_scores(w, s_kin, s_int, valid.astype(bool))}


def scoring_hold_lines_km(data_root: Path, icao: str, airfield: Optional[Any] = None) -> np.ndarray:
    """Hold lines (km) the criticality scores use: as the reference reads them from the root's pickle
    (:func:`stored_hold_lines_km`), else the map's hold-line nodes (``airfield``, loaded when not given).

    Every caller that builds a scene index (``descent scenes``, ``descent inspect``, the dataset) goes
    through here, so they share one cached index. Shapes: ``-> [M, 2]`` float64 km.
    """
    from descent_pyg.maps.sources import find_semantic_graph

    data_root = Path(data_root)
    has_pkl = any(data_root.glob(f"graph_data_*/{icao.lower()}/semantic_graph.pkl"))
    if has_pkl:
        hold = stored_hold_lines_km(find_semantic_graph(data_root, icao))
        if hold is not None:
            return hold
        log.warning("%s stores no hold_lines: hold lines from its graph nodes", data_root)
    else:
        log.warning("%s has no graph_data_*/%s/semantic_graph.pkl: hold lines from the shipped map", data_root,
                    icao.lower())
    if airfield is None:
        from descent_pyg.maps.airfield import load_airfield

        airfield = load_airfield(icao, data_root if has_pkl else None)
    return np.asarray(airfield.hold_line_xy, dtype=np.float64) / 1000.0

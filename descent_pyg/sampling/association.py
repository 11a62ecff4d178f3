"""Current-segment association: which directed segment an agent is on.

Rule (vectorised over agents):

1. Rank directed segments by the exact Euclidean distance from the agent to the segment's polyline.
   Twins share their geometry, so they tie; ties are broken by heading deviation. The candidates come
   from the shared dense kd-tree (:mod:`descent_pyg.sampling.index`); the query grows until the ranking
   of the first ``1 + heading_candidates`` segments is exact (no unseen segment can be nearer).
2. The heading of a segment is the travel direction of the polyline piece nearest to the agent (for
   the straight pieces of a segment this equals its centre heading).
3. If the nearest segment deviates from the agent's yaw by more than ``heading_threshold_deg``, the next
   ``heading_candidates`` segments are tried in order and the first consistent one is taken; if none is
   consistent, the nearest is kept.

Agents far from the graph (airborne on approach, parked at a stand) get their nearest segment: the
function never returns "none".
"""

from __future__ import annotations

from typing import Any, Optional, Tuple

import numpy as np

from descent_pyg.core.config import SamplerConfig
from descent_pyg.core.geometry import piece_distance, wrap_angle
from descent_pyg.sampling.index import SegmentIndex, segment_index

_FIRST_QUERY = 48  # dense points asked for in the first kd-tree query
_MAX_QUERY = 8192  # beyond this the candidate ranking is accepted as it is


def current_segments(table: Any, pos: np.ndarray, yaw: np.ndarray, cfg: SamplerConfig,
                     groups: Optional[np.ndarray] = None) -> np.ndarray:
    """Current directed segment of every agent.

    Args:
        table: The airfield's segment table (``af.segments``).
        pos: Agent positions, internal metric frame (m).
        yaw: Agent yaws (rad).
        cfg: Sampler configuration (``heading_threshold_deg``, ``heading_candidates``).
        groups: Optional group (e.g. scene) of each agent. The number of ranks that must be exact
            depends on the widest candidate list among the agents queried together; with ``groups``
            it is taken per group, so one call over many scenes returns exactly what one call per
            scene returns.

    Returns:
        Segment ids, int64.

    Shapes:
        pos ``[A, 2]``, yaw ``[A]``, groups ``[A]`` -> ``[A]``.
    """
    pos = np.asarray(pos, dtype=np.float64).reshape(-1, 2)
    yaw = np.asarray(yaw, dtype=np.float64).reshape(-1)
    out = np.empty(len(pos), dtype=np.int64)
    if len(pos) == 0:
        return out
    if groups is None:
        group = np.zeros(len(pos), dtype=np.int64)
    else:
        group = np.unique(np.asarray(groups).reshape(-1), return_inverse=True)[1].reshape(-1)
    index = segment_index(table)
    want = 1 + max(0, int(cfg.heading_candidates))
    threshold = np.deg2rad(cfg.heading_threshold_deg)
    todo = np.arange(len(pos))
    k = _FIRST_QUERY
    while len(todo):
        ids, dist, dev, m, settled = _ranked_candidates(index, pos[todo], yaw[todo], group[todo], k, want)
        if k >= _MAX_QUERY:
            settled[:] = True
        out[todo[settled]] = _choose(ids[settled], dist[settled], dev[settled], m[settled], threshold)
        todo = todo[~settled]
        k *= 4
    return out


def _ranked_candidates(
    index: SegmentIndex, pos: np.ndarray, yaw: np.ndarray, group: np.ndarray, k: int, want: int
) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Directed candidates ranked by (distance, heading deviation).

    Shapes:
        pos ``[B, 2]``, yaw ``[B]``, group ``[B]`` -> ids, dist, dev ``[B, 2C]`` (invalid: id -1, dist
        inf), m ``[B]`` (ranks that must be exact: ``min(want, 2 * widest candidate list of the
        group)``) and settled ``[B]`` bool (the first ``m`` ranks are exact).
    """
    total = len(index.dense_owner)
    k = min(k, total)
    pdist, pidx = index.dense_tree.query(pos, k=k)
    pdist, pidx = pdist.reshape(len(pos), k), pidx.reshape(len(pos), k)
    rows = np.sort(index.dense_owner[pidx], axis=1)  # [B, k] rows of phys (k <= total: no missing neighbours)
    dup = np.zeros_like(rows, dtype=bool)
    dup[:, 1:] = rows[:, 1:] == rows[:, :-1]
    count = (~dup).sum(axis=1)  # [B] distinct candidates
    width = int(count.max())
    keep = np.argsort(dup, axis=1, kind="stable")[:, :width]  # distinct rows first
    r = np.arange(len(pos))[:, None]
    rows, dup = rows[r, keep], dup[r, keep]  # [B, C]
    fwd = index.phys[rows]
    dist = np.full(fwd.shape, np.inf)
    tangent = np.zeros(fwd.shape)
    bi, ci = np.nonzero(~dup)  # only distinct candidates are measured
    dist[bi, ci], tangent[bi, ci] = _polyline_distance(index, rows[bi, ci], pos[bi])
    ids = np.concatenate([fwd, index.reverse[fwd]], axis=1)  # [B, 2C]
    dist2 = np.concatenate([dist, dist], axis=1)
    heading = np.concatenate([tangent, tangent + np.pi], axis=1)
    dev = np.abs(wrap_angle(heading - yaw[:, None]))
    order = np.lexsort((dev, dist2), axis=-1)
    ids, dist2, dev = ids[r, order], dist2[r, order], dev[r, order]
    ids[~np.isfinite(dist2)] = -1
    # An unseen polyline is at least (farthest seen dense point - half spacing) away.
    bound = pdist[:, -1] - 0.5 * index.dense_gap
    group_width = np.zeros(int(group.max()) + 1, dtype=np.int64)
    np.maximum.at(group_width, group, count)
    m = np.minimum(want, 2 * group_width[group])  # [B]
    settled = (dist2[r[:, 0], m - 1] <= bound) | (k >= total)
    return ids, dist2, dev, m, settled


def _polyline_distance(index: SegmentIndex, rows: np.ndarray, pos: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Exact distance from each point to a polyline of ``index.phys``, and the yaw of the nearest piece.

    Uses the pieces' vectors and squared lengths precomputed in the index.

    Shapes:
        rows ``[Q]`` (rows of ``index.phys``), pos ``[Q, 2]`` -> dist ``[Q]``, tangent yaw ``[Q]``.
    """
    d = piece_distance(pos[:, None, :], index.piece_start[rows], index.piece_vec[rows], index.piece_norm2[rows])  # [Q, P-1]
    best = np.argmin(d, axis=-1)
    q = np.arange(len(d))
    return d[q, best], index.piece_yaw[rows, best]


def _choose(ids: np.ndarray, dist: np.ndarray, dev: np.ndarray, m: np.ndarray, threshold: float) -> np.ndarray:
    """First heading-consistent candidate among each agent's first ``m``, else the nearest.

    Shapes:
        ids, dist, dev ``[B, 2C]``, m ``[B]`` -> ``[B]``.
    """
    top = int(m.max(initial=1))
    ok = (dev[:, :top] <= threshold) & np.isfinite(dist[:, :top]) & (np.arange(top)[None, :] < m[:, None])
    first = np.where(ok.any(axis=1), ok.argmax(axis=1), 0)
    return ids[np.arange(len(ids)), first]

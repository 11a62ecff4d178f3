"""Spatial indices over an airfield's segment table (kd-trees built once per table and reused).

Two trees are kept per :class:`~descent_pyg.maps.airfield.SegmentTable`:

- the *point* tree over the ``P`` resampled points of every directed segment (``N * P`` points, twins
  included), used by the radius and top-K samplers, whose contract is "any point of the segment";
- the *dense* tree over the polylines of the physical segments (one row per twin pair) resampled to at
  most :data:`DENSE_SPACING_M` between points, used by current-segment association to find candidate
  segments whose exact point-to-polyline distance is then computed.

:func:`segment_index` caches one :class:`SegmentIndex` per table object (weakly, keyed by identity), so
every sampler and every call on the same airfield shares the trees.
"""

from __future__ import annotations

import weakref
from typing import Any, Callable, Dict, Tuple

import numpy as np
from scipy.spatial import cKDTree

# Largest gap between consecutive points of the dense association tree (m). The nearest dense point of
# a polyline is at most half this farther away than the polyline itself.
DENSE_SPACING_M = 2.0

_INDEX_CACHE: Dict[int, Tuple[Any, "SegmentIndex"]] = {}


class SegmentIndex:
    """kd-trees over one segment table.

    Args:
        table: A segment table (``points [N, P, 2]``, ``reverse [N]`` and the other ``SegmentTable``
            fields).

    Attributes:
        num_segments: ``N``.
        point_tree: cKDTree over ``points.reshape(-1, 2)``; ``point_owner [N * P]`` gives the segment.
        phys: ``[M]`` int64 physical segment ids (the smaller id of each twin pair).
        dense_tree: cKDTree over the densified polylines of ``phys``; ``dense_owner`` gives the row in
            ``phys`` of each dense point; ``dense_gap`` is the largest gap between consecutive points.
        piece_start, piece_vec: ``[M, P-1, 2]`` start and vector of each polyline piece of ``phys``;
            piece_norm2 ``[M, P-1]`` its squared length (at least 1e-12), piece_yaw ``[M, P-1]`` its yaw.
    """

    def __init__(self, table: Any) -> None:
        points = np.asarray(table.points, dtype=np.float64)
        n, p, _ = points.shape
        self.num_segments = n
        self.points = points
        self.reverse = np.asarray(table.reverse, dtype=np.int64)
        self.point_tree = cKDTree(points.reshape(-1, 2))
        self.point_owner = np.repeat(np.arange(n, dtype=np.int64), p)
        self.phys = np.flatnonzero(np.arange(n) <= self.reverse).astype(np.int64)
        dense, owner, self.dense_gap = _densify(points[self.phys], DENSE_SPACING_M)
        self.dense_tree = cKDTree(dense)
        self.dense_owner = owner
        start, end = points[self.phys, :-1], points[self.phys, 1:]  # [M, P-1, 2] polyline pieces
        self.piece_start = start
        self.piece_vec = end - start
        self.piece_norm2 = np.maximum((self.piece_vec * self.piece_vec).sum(-1), 1e-12)  # [M, P-1]
        self.piece_yaw = np.arctan2(self.piece_vec[..., 1], self.piece_vec[..., 0])  # [M, P-1]

    def nearest_segments(self, xy: np.ndarray, k: int) -> np.ndarray:
        """The ``k`` segments with the nearest points to one position, nearest first.

        Segments are ranked by their nearest point; twins (identical points) tie and come in either
        order. Returns fewer than ``k`` ids only when the table has fewer than ``k`` segments.

        Shapes:
            xy ``[2]`` -> ``[min(k, N)]`` int64.
        """
        k = min(int(k), self.num_segments)
        total = len(self.point_owner)
        q = min(total, max(4 * k, 16))
        while True:
            _, idx = self.point_tree.query(np.asarray(xy, dtype=np.float64), k=q)
            idx = np.atleast_1d(idx)
            owners = self.point_owner[idx[idx < total]]
            _, first = np.unique(owners, return_index=True)
            if len(first) >= k or q >= total:
                return owners[np.sort(first)][:k]
            q = min(total, q * 4)

    def within_radius(self, xy: np.ndarray, radius: float) -> np.ndarray:
        """Segments with any point within ``radius`` metres of ``xy``, sorted unique.

        Shapes:
            xy ``[2]`` -> ``[S]`` int64.
        """
        idx = self.point_tree.query_ball_point(np.asarray(xy, dtype=np.float64), r=float(radius))
        return np.unique(self.point_owner[np.asarray(idx, dtype=np.int64)])


def _densify(polylines: np.ndarray, spacing: float) -> Tuple[np.ndarray, np.ndarray, float]:
    """Resample polylines so that no two consecutive points are more than ``spacing`` apart.

    Returns the points, their owner rows and the largest gap actually left between consecutive points.

    Shapes:
        polylines ``[M, P, 2]`` -> points ``[Q, 2]``, owner ``[Q]`` int64 (row of ``polylines``).
    """
    m, p, _ = polylines.shape
    a = polylines[:, :-1].reshape(-1, 2)  # [M*(P-1), 2]
    b = polylines[:, 1:].reshape(-1, 2)
    piece_len = np.linalg.norm(b - a, axis=1)
    steps = np.maximum(1, np.ceil(piece_len / spacing).astype(np.int64))  # sub-points per piece
    piece = np.repeat(np.arange(len(a)), steps)
    start = np.cumsum(steps) - steps
    frac = (np.arange(len(piece)) - start[piece]) / steps[piece]
    inner = a[piece] + frac[:, None] * (b[piece] - a[piece])
    owner = piece // (p - 1)
    last = polylines[:, -1]
    gap = float((piece_len / steps).max(initial=0.0))
    return np.concatenate([inner, last]), np.concatenate([owner, np.arange(m)]).astype(np.int64), gap


def segment_index(table: Any) -> SegmentIndex:
    """The shared :class:`SegmentIndex` of ``table``, built on first use.

    Args:
        table: A segment table object; the index lives as long as the table does (tables that do not
            support weak references, e.g. ``SimpleNamespace``, are kept alive by the cache).

    Returns:
        The cached index.
    """
    return per_table(_INDEX_CACHE, table, SegmentIndex)


def per_table(cache: Dict[int, Tuple[Any, Any]], table: Any, build: Callable[[Any], Any]) -> Any:
    """``build(table)``, computed once per table object and kept in ``cache`` while the table lives.

    The entry is keyed by identity and dropped when the table is garbage-collected (tables without
    weak-reference support are kept alive by the cache).
    """
    key = id(table)
    hit = cache.get(key)
    if hit is not None and hit[0]() is table:
        return hit[1]
    value = build(table)
    try:
        ref: Any = weakref.ref(table, lambda _ref, k=key: cache.pop(k, None))
    except TypeError:  # objects without weak-reference support are kept alive by the cache
        ref = lambda: table  # noqa: E731
    cache[key] = (ref, value)
    return value

"""Per-airfield segment arrays for scene subgraph extraction, computed once per segment table.

A scene gathers its ``segment`` nodes and its ``('segment', 'succ', 'segment')`` edges from these arrays
instead of converting and recomputing them for every scene: the node attributes are stored already in
the heterograph's dtypes, and the ``succ`` edges carry their relative-pose attributes, which depend only
on the two segments' centre poses. :func:`segment_arrays` caches one :class:`SegmentArrays` per table
object (like :func:`~descent_pyg.sampling.index.segment_index`).
"""

from __future__ import annotations

from typing import Any, Dict, Tuple

import numpy as np

from descent_pyg.core.geometry import relative_pose
from descent_pyg.sampling.index import per_table

_ARRAYS_CACHE: Dict[int, Tuple[Any, "SegmentArrays"]] = {}


class SegmentArrays:
    """Node attributes and ``succ`` edges of one segment table, ready to be sliced per scene.

    Args:
        table: A segment table (``local_points``, ``center``, ``heading``, ``length``, ``seg_type``,
            ``succ``).

    Attributes:
        points: ``[N, P, 2]`` float32 points in each segment's frame.
        center, heading: ``[N, 2]``, ``[N]`` float64 centre poses; ``pos``, ``yaw`` the float32 copies.
        seg_type: ``[N]`` int64; length: ``[N]`` float32.
        succ: ``[2, E]`` int64 successor edges; succ_attr: ``[E, 4]`` float32 relative pose of each
            edge's source seen from its target (:func:`~descent_pyg.core.geometry.relative_pose`).
    """

    def __init__(self, table: Any) -> None:
        self.center = np.asarray(table.center, dtype=np.float64)
        self.heading = np.asarray(table.heading, dtype=np.float64)
        self.num_segments = len(self.heading)
        self.points = np.ascontiguousarray(table.local_points, dtype=np.float32)
        self.pos = self.center.astype(np.float32)
        self.yaw = self.heading.astype(np.float32)
        self.seg_type = np.asarray(table.seg_type).astype(np.int64)
        self.length = np.asarray(table.length).astype(np.float32)
        self.succ = np.asarray(table.succ, dtype=np.int64).reshape(2, -1)
        src, dst = self.succ
        self.succ_attr = relative_pose(self.center[src], self.heading[src], self.center[dst], self.heading[dst])

    def local_ids(self, seg_ids: np.ndarray) -> np.ndarray:
        """``[N]`` map global segment id -> position in ``seg_ids`` (-1 outside)."""
        local = np.full(self.num_segments, -1, dtype=np.int64)
        local[seg_ids] = np.arange(len(seg_ids))
        return local

    def induced_succ(self, local: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """``succ`` edges with both ends in a set, in the table's edge order, relabelled to the set.

        Args:
            local: The set's :meth:`local_ids`.

        Returns:
            ``(edge_index [2, E'], edge_attr [E', 4])``: local endpoints and the edges' relative poses.
        """
        src, dst = local[self.succ[0]], local[self.succ[1]]  # [E]
        keep = np.flatnonzero((src >= 0) & (dst >= 0))
        return np.stack([src[keep], dst[keep]]), self.succ_attr[keep]


def segment_arrays(table: Any) -> SegmentArrays:
    """The shared :class:`SegmentArrays` of ``table``, built on first use (lives as long as the table)."""
    return per_table(_ARRAYS_CACHE, table, SegmentArrays)

"""Potential Reachable Set (PRS) of every directed segment, precomputed as CSR and cached on disk.

``PRS(s)`` is the union of

- the *forward* set: segments reachable from ``s`` in at most ``d`` ``succ`` hops, where ``d`` is
  ``cfg.forward_depth[type of s]`` (``s`` itself is hop 0);
- the *runway lines*: when ``cfg.whole_runway`` and the forward set holds a segment of runway ``r``
  (``runway_id >= 0``), every segment of runway ``r`` in both directions. The added lines are not
  expanded further;
- the *backward* set: segments from which ``s`` is reachable in at most ``cfg.backward_depth`` hops
  (the path already taken).

The traversal is a level-synchronous BFS for all start segments at once on sparse boolean matrices
(``F_{k+1} = (F_k @ A) & ~R_k``), so its cost is the total set size times the branching. The result is
stored as int32 CSR (``indptr [N+1]``, ``indices [nnz]``, sorted within rows) in an npz file in the
maps cache directory, keyed by a hash of the graph arrays that define it (``succ``, ``seg_type``,
``runway_id``), the PRS fields of :class:`~descent_pyg.core.config.SamplerConfig` and
:data:`PRS_VERSION`; it is rebuilt when any of them changes and written atomically.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional

import numpy as np
import scipy.sparse as sp

from descent_pyg.core.config import MapConfig, SamplerConfig
from descent_pyg.core.errors import DescentInputError
from descent_pyg.core.keys import SEGMENT_TYPES
from descent_pyg.maps.cache import cache_dir as maps_cache_dir

log = logging.getLogger(__name__)

PRS_VERSION = 1  # bump when the PRS definition or the file layout changes
PRS_FIELDS = ("forward_depth", "backward_depth", "whole_runway")


@dataclass
class PRSTable:
    """Potential Reachable Sets of all ``N`` segments in CSR form.

    Attributes:
        indptr: ``[N + 1]`` int32; row ``s`` is ``indices[indptr[s]:indptr[s + 1]]``.
        indices: ``[nnz]`` int32, sorted within each row.
        build_seconds: Time the precompute took (when it was built, also for a cached table).
        cached: Whether this table was read from the disk cache.
    """

    indptr: np.ndarray
    indices: np.ndarray
    build_seconds: float = 0.0
    cached: bool = False

    @property
    def num_segments(self) -> int:
        return len(self.indptr) - 1

    def row(self, seg: int) -> np.ndarray:
        """PRS of one segment: sorted unique int32 ids (a view, do not modify).

        Shapes:
            -> ``[S]``.
        """
        return self.indices[self.indptr[seg] : self.indptr[seg + 1]]

    def union(self, segs: np.ndarray) -> np.ndarray:
        """Sorted unique union of the PRS of several segments.

        Shapes:
            segs ``[A]`` -> ``[S]`` int64.
        """
        segs = np.asarray(segs, dtype=np.int64).reshape(-1)
        if len(segs) == 1:
            return self.row(int(segs[0])).astype(np.int64)
        parts = [self.row(int(s)) for s in segs]
        return np.unique(np.concatenate(parts)).astype(np.int64) if parts else np.empty(0, np.int64)

    def sizes(self) -> np.ndarray:
        """``[N]`` set size of every segment."""
        return np.diff(self.indptr)


def forward_depths(seg_type: np.ndarray, cfg: SamplerConfig) -> np.ndarray:
    """Forward depth limit of every segment from its type.

    Shapes:
        seg_type ``[N]`` -> ``[N]`` int64.
    """
    missing = [t for t in SEGMENT_TYPES if t not in cfg.forward_depth]
    unknown = sorted(set(cfg.forward_depth) - set(SEGMENT_TYPES))
    if missing or unknown:
        raise DescentInputError(
            f"forward_depth needs exactly the keys {list(SEGMENT_TYPES)} (missing {missing}, unknown {unknown})",
            field="sampler.forward_depth",
        )
    table = np.array([int(cfg.forward_depth[t]) for t in SEGMENT_TYPES], dtype=np.int64)
    if (table < 0).any() or cfg.backward_depth < 0:
        raise DescentInputError("PRS depths must be >= 0", field="sampler.forward_depth")
    return table[np.asarray(seg_type, dtype=np.int64)]


def _bfs(adj: sp.csr_matrix, seeds: np.ndarray, depth: int) -> sp.csr_matrix:
    """Rows = seeds, columns = segments reachable in <= ``depth`` hops over ``adj`` (bool CSR)."""
    n = adj.shape[0]
    ones = np.ones(len(seeds), dtype=bool)
    reach = sp.csr_matrix((ones, (np.arange(len(seeds)), seeds)), shape=(len(seeds), n))
    frontier = reach
    for _ in range(depth):
        step = (frontier @ adj).astype(bool)
        frontier = (step > reach).tocsr()  # newly reached only
        if frontier.nnz == 0:
            break
        reach = (reach + frontier).tocsr()
    return reach


def _adjacency(succ: np.ndarray, n: int) -> sp.csr_matrix:
    succ = np.asarray(succ, dtype=np.int64).reshape(2, -1)
    return sp.csr_matrix((np.ones(succ.shape[1], dtype=bool), (succ[0], succ[1])), shape=(n, n))


def compute_prs(succ: np.ndarray, seg_type: np.ndarray, runway_id: np.ndarray, cfg: SamplerConfig) -> PRSTable:
    """Precompute the PRS of every segment (no cache).

    Args:
        succ: Successor edges a -> b.
        seg_type: Segment type codes (``core.keys``).
        runway_id: Runway index per segment, -1 if none.
        cfg: Sampler configuration (``forward_depth``, ``backward_depth``, ``whole_runway``).

    Returns:
        The CSR table.

    Shapes:
        succ ``[2, E]``, seg_type ``[N]``, runway_id ``[N]``.
    """
    t0 = time.perf_counter()
    n = len(seg_type)
    adj = _adjacency(succ, n)
    depth = forward_depths(seg_type, cfg)
    total = sp.csr_matrix((n, n), dtype=bool)
    for d in np.unique(depth):
        seeds = np.flatnonzero(depth == d)
        fwd = _bfs(adj, seeds, int(d))
        place = sp.csr_matrix((np.ones(len(seeds), dtype=bool), (seeds, np.arange(len(seeds)))), shape=(n, len(seeds)))
        total = total + place @ fwd
    if cfg.whole_runway:
        rid = np.asarray(runway_id, dtype=np.int64)
        on = np.flatnonzero(rid >= 0)
        member = sp.csr_matrix((np.ones(len(on), dtype=bool), (on, rid[on])), shape=(n, int(rid.max(initial=-1)) + 1))
        reached = (total @ member).astype(bool)  # [N, R]
        total = total + reached @ member.T
    if cfg.backward_depth > 0:
        total = total + _bfs(adj.T.tocsr(), np.arange(n), int(cfg.backward_depth))
    total = total.tocsr()
    total.sum_duplicates()
    total.sort_indices()
    table = PRSTable(total.indptr.astype(np.int32), total.indices.astype(np.int32), time.perf_counter() - t0)
    log.debug("PRS of %d segments: %d entries in %.3f s", n, len(table.indices), table.build_seconds)
    return table


def prs_cache_key(succ: np.ndarray, seg_type: np.ndarray, runway_id: np.ndarray, cfg: SamplerConfig) -> str:
    """Hash of everything the PRS depends on (graph arrays, PRS config fields, code version)."""
    h = hashlib.sha256()
    for arr in (succ, seg_type, runway_id):
        a = np.ascontiguousarray(arr, dtype=np.int64)
        h.update(str(a.shape).encode())
        h.update(a.tobytes())
    fields = {name: getattr(cfg, name) for name in PRS_FIELDS}
    h.update(json.dumps({"fields": fields, "version": PRS_VERSION}, sort_keys=True).encode())
    return h.hexdigest()[:20]


def load_prs(af: Any, cfg: SamplerConfig, cache_dir: Optional[Path] = None, use_cache: bool = True) -> PRSTable:
    """PRS table of an airfield, from the disk cache when it matches, else built (and cached).

    Args:
        af: An :class:`~descent_pyg.maps.airfield.Airfield` (uses ``segments`` and ``icao``).
        cfg: Sampler configuration.
        cache_dir: Directory for the npz; default: the maps cache directory
            (:func:`descent_pyg.maps.cache.cache_dir` of ``af.cfg``) under ``prs/``.
        use_cache: False builds without reading or writing the cache.

    Returns:
        The table (``cached`` tells whether it came from disk).
    """
    seg = af.segments
    args = (seg.succ, seg.seg_type, seg.runway_id)
    if not use_cache:
        return compute_prs(*args, cfg)
    root = Path(cache_dir) if cache_dir is not None else maps_cache_dir(getattr(af, "cfg", None) or MapConfig()) / "prs"
    path = root / f"{str(af.icao).lower()}_prs_{prs_cache_key(*args, cfg)}.npz"
    if path.exists():
        try:
            with np.load(path) as z:
                table = PRSTable(z["indptr"], z["indices"], float(z["build_seconds"]), cached=True)
            if table.num_segments == len(seg.seg_type):
                return table
        except (OSError, KeyError, ValueError) as exc:
            log.warning("ignoring unreadable PRS cache %s (%s); rebuilding", path, exc)
    table = compute_prs(*args, cfg)
    _write_atomic(path, table)
    return table


def _write_atomic(path: Path, table: PRSTable) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".npz.tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, indptr=table.indptr, indices=table.indices, build_seconds=np.float64(table.build_seconds))
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise

"""Paired differences between two models scored on the same test scenes, with a bootstrap interval.

For runs A and B trained with the same seeds and scored on the same scenes, ``d[s, i] = A[s, i] - B[s, i]``
(seed ``s``, scene ``i``). The estimate is the mean of ``d``; its 95 % interval comes from a two-level
bootstrap that resamples seeds and, independently, scenes (the same scene draw for every seed, since the
scenes are shared), so it holds both the training-seed spread and the test-set sampling error.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from typing import Sequence

import numpy as np

REPLICATES = 2000


@dataclass(frozen=True)
class PairedDifference:
    """``mean`` of ``A - B`` with its bootstrap interval ``[low, high]`` over ``seeds`` seeds and ``scenes`` scenes."""

    mean: float
    low: float
    high: float
    seeds: int
    scenes: int

    @property
    def excludes_zero(self) -> bool:
        return self.low > 0 or self.high < 0


def stable_seed(name: str) -> int:
    """A bootstrap seed from a comparison's name, so the report is the same whatever order it is built in."""
    return int.from_bytes(hashlib.sha256(name.encode()).digest()[:8], "little")


def paired_bootstrap(a: np.ndarray, b: np.ndarray, name: str, replicates: int = REPLICATES,
                     level: float = 0.95) -> PairedDifference:
    """Mean difference ``a - b`` and its bootstrap interval.

    Args:
        a, b: per-seed, per-scene values ``[S, N]`` (NaN where undefined); scenes undefined for any seed of
            either model are left out.
        name: the comparison's name (seeds the bootstrap).

    Raises:
        ValueError: for arrays of different shapes, or no scene defined for both.
    """
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 2:
        raise ValueError(f"paired values need equal [seeds, scenes] shapes, got {a.shape} and {b.shape}")
    d = a - b
    d = d[:, np.isfinite(d).all(axis=0)]  # [S, N]
    s, n = d.shape
    if n == 0 or s == 0:
        raise ValueError(f"{name}: no scene is defined for both models")
    rng = np.random.default_rng(stable_seed(name))
    per_seed = np.empty((replicates, s))
    for r in range(replicates):  # each replicate: one scene draw shared by the seeds, then a seed draw
        idx = rng.integers(0, n, n)
        per_seed[r] = d[:, idx].mean(axis=1)
    seed_idx = rng.integers(0, s, (replicates, s))
    stats = np.take_along_axis(per_seed, seed_idx, axis=1).mean(axis=1)  # [R]
    tail = (1.0 - level) / 2.0
    low, high = np.quantile(stats, [tail, 1.0 - tail])
    return PairedDifference(float(d.mean()), float(low), float(high), s, n)


def align(keys_a: Sequence[str], keys_b: Sequence[str]) -> tuple:
    """Index arrays ``(ia, ib)`` of the scenes both key lists hold, in ``keys_a`` order."""
    pos = {k: i for i, k in enumerate(keys_b)}
    ia = [i for i, k in enumerate(keys_a) if k in pos]
    return np.asarray(ia, dtype=np.int64), np.asarray([pos[keys_a[i]] for i in ia], dtype=np.int64)

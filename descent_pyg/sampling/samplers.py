"""Context samplers: which segments of the airfield make up a scene, behind one interface.

- ``prs``: the Potential Reachable Set of the focal agent's current segment (:mod:`.prs`);
- ``radius``: segments with any point within ``cfg.radius_m`` of the focal agent;
- ``topk``: the ``cfg.topk`` segments with the nearest points to the focal agent.

With ``union_all`` the set is the union over all agents' sets. A sampler never returns an empty set:
if the rule selects nothing (e.g. every agent is farther than ``radius_m`` from the graph, or there are
no agents' sets to unite), it falls back to the ``cfg.topk`` segments nearest to the focal agent and
logs that at debug level. Results are sorted unique int64 segment ids.
"""

from __future__ import annotations

import logging
from abc import ABC, abstractmethod
from typing import Any, Dict, Optional, Type

import numpy as np

from descent_pyg.core.config import SamplerConfig
from descent_pyg.core.errors import DescentInputError
from descent_pyg.sampling.association import current_segments
from descent_pyg.sampling.index import segment_index
from descent_pyg.sampling.prs import PRSTable, load_prs

log = logging.getLogger(__name__)


class ContextSampler(ABC):
    """Selects the context segments of a scene.

    Args:
        af: The airfield (``segments`` is used).
        cfg: Sampler configuration.
    """

    def __init__(self, af: Any, cfg: SamplerConfig) -> None:
        self.af = af
        self.cfg = cfg
        self.index = segment_index(af.segments)

    def sample(self, pos: np.ndarray, yaw: np.ndarray, focal: int, union_all: Optional[bool] = None,
               cur: Optional[np.ndarray] = None) -> np.ndarray:
        """Context segment ids of a scene.

        Args:
            pos: Positions of the scene's agents (m, internal frame).
            yaw: Their yaws (rad).
            focal: Row of the focal agent in ``pos``.
            union_all: Unite all agents' sets; ``None`` uses ``cfg.union_all_agents``.
            cur: The agents' current segments (:func:`current_segments` of ``pos, yaw``) when the caller
                has them already; samplers that need them reuse them instead of recomputing.

        Returns:
            Sorted unique int64 segment ids, never empty.

        Shapes:
            pos ``[A, 2]``, yaw ``[A]``, cur ``[A]`` -> ``[S]``.
        """
        pos = np.asarray(pos, dtype=np.float64).reshape(-1, 2)
        yaw = np.asarray(yaw, dtype=np.float64).reshape(-1)
        if not 0 <= focal < len(pos):
            raise DescentInputError(f"focal agent {focal} out of range for {len(pos)} agents", field="focal")
        union = self.cfg.union_all_agents if union_all is None else union_all
        rows = np.arange(len(pos)) if union else np.array([focal])
        ids = self._select(pos[rows], yaw[rows], None if cur is None else np.asarray(cur)[rows])
        if len(ids) == 0:
            log.debug("%s sampler selected nothing; falling back to the %d nearest", self.name, self.cfg.topk)
            ids = np.sort(self.index.nearest_segments(pos[focal], self.cfg.topk))
        return ids

    @property
    def name(self) -> str:
        return type(self).__name__

    @abstractmethod
    def _select(self, pos: np.ndarray, yaw: np.ndarray, cur: Optional[np.ndarray] = None) -> np.ndarray:
        """Sorted unique ids for the given agents (may be empty); ``cur`` = their current segments or None.

        Shapes:
            pos ``[B, 2]``, yaw ``[B]``, cur ``[B]`` -> ``[S]`` int64.
        """


class PRSSampler(ContextSampler):
    """PRS of each agent's current segment (:func:`current_segments`), precomputed and cached.

    Args:
        af: The airfield.
        cfg: Sampler configuration.
        prs: A precomputed table; default :func:`load_prs` (disk cache).
    """

    def __init__(self, af: Any, cfg: SamplerConfig, prs: Optional[PRSTable] = None) -> None:
        super().__init__(af, cfg)
        self.prs = prs if prs is not None else load_prs(af, cfg)

    def _select(self, pos: np.ndarray, yaw: np.ndarray, cur: Optional[np.ndarray] = None) -> np.ndarray:
        return self.prs.union(current_segments(self.af.segments, pos, yaw, self.cfg) if cur is None else cur)


class RadiusSampler(ContextSampler):
    """Segments with any point within ``cfg.radius_m`` of an agent."""

    def _select(self, pos: np.ndarray, yaw: np.ndarray, cur: Optional[np.ndarray] = None) -> np.ndarray:
        parts = [self.index.within_radius(p, self.cfg.radius_m) for p in pos]
        return np.unique(np.concatenate(parts)) if len(parts) > 1 else parts[0]


class TopKSampler(ContextSampler):
    """The ``cfg.topk`` segments with the nearest points to an agent (exactly K when N >= K)."""

    def _select(self, pos: np.ndarray, yaw: np.ndarray, cur: Optional[np.ndarray] = None) -> np.ndarray:
        return np.unique(np.concatenate([self.index.nearest_segments(p, self.cfg.topk) for p in pos]))


SAMPLERS: Dict[str, Type[ContextSampler]] = {"prs": PRSSampler, "radius": RadiusSampler, "topk": TopKSampler}


def build_sampler(af: Any, cfg: SamplerConfig) -> ContextSampler:
    """The sampler named by ``cfg.name``.

    Raises:
        DescentInputError: Unknown sampler name (field ``sampler.name``).
    """
    if cfg.name not in SAMPLERS:
        raise DescentInputError(f"unknown sampler {cfg.name!r}; choose one of {sorted(SAMPLERS)}", field="sampler.name")
    return SAMPLERS[cfg.name](af, cfg)

"""Focal (ego) agent selection among the agents valid for evaluation.

Strategies: ``random`` (seeded, uniform over valid agents), ``critical`` (the highest critical score,
first on ties) and ``amelia_top5`` (Amelia's rule, uniform among the 5 highest critical scores). Amelia's
top-5 may include invalid agents; ours ranks only valid ones, so every focal agent has ``[ORG]`` future
points to score.
"""

from __future__ import annotations

import numpy as np

from descent_pyg.core.errors import DescentInputError

STRATEGIES = ("random", "critical", "amelia_top5")
AMELIA_TOP_K = 5
CRITICAL_COLUMN = 2


def select_focal(scene: "object", strategy: str, rng: np.random.Generator) -> int:
    """Index (into the scene's agents) of the focal agent.

    Args:
        scene: any object with ``valid [N]`` bool and ``scores [N, 3]`` (kinematic, interactive, critical),
            e.g. :class:`~descent_pyg.data.scene_index.Scene`.
        strategy: one of :data:`STRATEGIES`.
        rng: random generator (used by ``random`` and ``amelia_top5``).
    """
    valid = np.flatnonzero(np.asarray(scene.valid))
    if valid.size == 0:
        raise ValueError("scene has no valid agent")
    if strategy == "random":
        return int(rng.choice(valid))
    crit = np.asarray(scene.scores)[valid, CRITICAL_COLUMN]
    ranked = valid[np.argsort(-crit, kind="stable")]
    if strategy == "critical":
        return int(ranked[0])
    if strategy == "amelia_top5":
        return int(rng.choice(ranked[:AMELIA_TOP_K]))
    raise DescentInputError(f"unknown focal strategy {strategy!r}; choose from {STRATEGIES}", field="focal")

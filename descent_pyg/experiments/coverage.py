"""How much of where the focal agents go each context sampler's segments cover (no model involved)."""

from __future__ import annotations

from pathlib import Path
from typing import Dict, List, Mapping, Optional, Sequence

import torch

from descent_pyg.core.config import load_config
from descent_pyg.core.geometry_t import to_world_t
from descent_pyg.core.keys import AGENT, SEGMENT
from descent_pyg.data.dataset import AmeliaSceneDataset
from descent_pyg.experiments.grid import CELL_OVERRIDES, base_config_path

SAMPLERS = ("prs", "radius", "topk")


def sampler_coverage(data_root: Path, airport: str, samplers: Sequence[str] = SAMPLERS, focal: str = "critical",
                     every: int = 1, radius_m: float = 25.0, steps: Sequence[int] = (20, 50),
                     extra: Optional[Mapping[str, object]] = None) -> Dict[str, Dict[str, float]]:
    """For every ``every``-th test scene of ``airport``: whether the focal agent's true position ``s`` seconds
    ahead (each of ``steps``) lies within ``radius_m`` of a point of a context segment, and the context's size.
    The configs are the experiment grid's (with ``extra`` keys on top), so the contexts are the models' own.

    Returns:
        ``{sampler: {"scenes", "segments", "agents", "coverage@<s>"...}}`` (sizes are means per scene).
    """
    if every < 1:
        raise ValueError(f"every must be >= 1, got {every}")
    out: Dict[str, Dict[str, float]] = {}
    for name in samplers:
        cfg = load_config(base_config_path(), {"data.data_root": str(data_root), "data.airports": [airport],
                                               **CELL_OVERRIDES[name], **(extra or {})})
        ds = AmeliaSceneDataset(cfg, "test", focal=focal)
        items = ds.__getitems__(list(range(0, len(ds), every)))
        hits: Dict[int, List[bool]] = {t: [] for t in steps}
        segments, agents = [], []
        for item in items:
            agent, seg = item[AGENT], item[SEGMENT]
            f = int(agent.focal.nonzero()[0])
            fut = to_world_t(agent.fut[f:f + 1, :, :2], agent.pos[f:f + 1], agent.yaw[f:f + 1])[0]  # [F, 2]
            pts = to_world_t(seg.points, seg.pos, seg.yaw).reshape(-1, 2)  # [S * P, 2]
            segments.append(seg.points.shape[0])
            agents.append(agent.pos.shape[0])
            for t in steps:
                if bool(agent.fut_mask[f, t - 1]) and len(pts):
                    hits[t].append(float(torch.cdist(fut[t - 1:t], pts).min()) <= radius_m)
        n = max(len(items), 1)
        out[name] = {"scenes": len(items), "segments": round(sum(segments) / n, 2), "agents": round(sum(agents) / n, 2),
                     **{f"coverage@{t}": round(sum(h) / max(len(h), 1), 4) for t, h in hits.items()}}
    return out

"""How well the candidate routes cover where the focal agents go: a probe of ``sampling.routes`` without a model.

For every focal agent of a split, the ground truth is compared with the agent's candidate routes (the
``route`` nodes the dataset builds for the route decoder): a scene is *covered* when the ground truth's
mean distance to some route (every 5th future step, :func:`~descent_pyg.losses.route_assignment.route_distance`,
the distance the loss assigns routes by) is at most ``tol_m``. Shares are given per manoeuvre class and,
for turning scenes, per type of the agent's current segment (a landing roll's exits are a runway case).
A route the agent follows but no candidate covers can never be predicted by the route decoder.
"""

from __future__ import annotations

from pathlib import Path
from typing import Dict, Optional

import torch
from torch_geometric.loader import DataLoader

from descent_pyg.core.config import Config
from descent_pyg.core.keys import AGENT, SEGMENT, SEGMENT_TYPES
from descent_pyg.data.dataset import AmeliaSceneDataset
from descent_pyg.losses.route_assignment import STEP_STRIDE, route_distance
from descent_pyg.metrics import MANOEUVRES, classify_manoeuvre
from descent_pyg.model.route_decoder import routes_dense
from descent_pyg.model.tokens import current_segment_index, focal_index
from descent_pyg.training.step import focal_targets


@torch.no_grad()
def route_coverage(cfg: Config, data_root: Path, split: str = "val", focal: str = "critical", tol_m: float = 25.0,
                   max_scenes: Optional[int] = None) -> Dict[str, Dict[str, float]]:
    """``{group: {"scenes": n, "covered": share}}`` for ``all``, every manoeuvre class and ``turning on <type>``
    (the type of the focal agent's current segment, or ``off graph``)."""
    if max_scenes is not None:
        cfg.data.max_scenes_per_split = max_scenes
    ds = AmeliaSceneDataset(cfg, split, data_root=data_root, focal=focal)
    hits: Dict[str, list] = {}
    every = slice(STEP_STRIDE - 1, None, STEP_STRIDE)
    for batch in DataLoader(ds, batch_size=64):
        gt, mask = focal_targets(batch)
        f = focal_index(batch)
        classes = classify_manoeuvre(gt, mask, batch[AGENT].hist[f][:, -1, 3])
        pts, _ = routes_dense(batch)
        covered = route_distance(pts, gt[:, every], mask[:, every]).min(-1).values <= tol_m  # [B]
        cur = current_segment_index(batch)[f]
        seg_type = batch[SEGMENT].seg_type[cur.clamp_min(0)]
        for i in range(len(covered)):
            groups = ["all", MANOEUVRES[int(classes[i])]]
            if MANOEUVRES[int(classes[i])] == "turning":
                groups.append("turning on " + (SEGMENT_TYPES[int(seg_type[i])] if int(cur[i]) >= 0 else "off graph"))
            for g in groups:
                hits.setdefault(g, []).append(bool(covered[i]))
    return {g: {"scenes": len(v), "covered": sum(v) / len(v)} for g, v in hits.items()}


def coverage_markdown(result: Dict[str, Dict[str, float]]) -> str:
    """The probe as a markdown table."""
    rows = ["| scenes | n | covered |", "|---|---|---|"]
    rows += [f"| {g} | {r['scenes']} | {r['covered']:.3f} |" for g, r in result.items()]
    return "\n".join(rows)

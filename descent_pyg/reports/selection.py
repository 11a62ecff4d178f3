"""Where a route-decoder checkpoint loses its turns: the candidates, or the choice of k modes among them.

For every focal agent of a split, the route decoder's ``C`` candidates are scored four ways, per manoeuvre
class (:mod:`descent_pyg.metrics.manoeuvre`): all candidates (the best any choice of modes could do), the
``k`` most confident, end-point suppression (:func:`~descent_pyg.model.route_decoder.select_modes`) and
coverage selection (:func:`~descent_pyg.model.route_decoder.select_coverage`). Figures: minFDE at the last
valid step (m) and the lateral hit rate. A large gap between "all candidates" and a selection says the
confidences, not the anchors, are what loses the turns.
"""

from __future__ import annotations

from pathlib import Path
from typing import Dict

import torch
from torch_geometric.loader import DataLoader

from descent_pyg.core.errors import DescentInputError
from descent_pyg.core.keys import AGENT
from descent_pyg.data.dataset import AmeliaSceneDataset
from descent_pyg.metrics import MANOEUVRES, classify_manoeuvre, lateral_hit, min_fde
from descent_pyg.model.route_decoder import select_coverage, select_modes
from descent_pyg.training.evaluate import model_from_checkpoint
from descent_pyg.training.step import focal_targets

POLICIES = ("all_candidates", "top_k", "nms", "coverage")


def _pick(loc: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """``loc [B, C, F, D]`` at ``index [B, k]`` -> ``[B, k, F, D]``."""
    return loc[torch.arange(loc.shape[0])[:, None], index]


@torch.no_grad()
def selection_probe(checkpoint: Path, data_root: Path, max_scenes: int = 3000, focal: str = "critical",
                    split: str = "test") -> Dict[str, Dict[str, Dict[str, float]]]:
    """``{class or "all": {policy: {"min_fde": m, "lateral_hit": rate, "count": n}}}`` over up to ``max_scenes``.

    Raises:
        DescentInputError: when the checkpoint's decoder has no candidates (``model.decoder: query``).
    """
    model, cfg = model_from_checkpoint(Path(checkpoint))
    if cfg.model.decoder != "route":
        raise DescentInputError("the selection probe needs a route-decoder checkpoint", file=checkpoint,
                                field="model.decoder")
    cfg.data.max_scenes_per_split = max_scenes
    ds = AmeliaSceneDataset(cfg, split, data_root=data_root, focal=focal)
    k, gap = cfg.model.num_modes, cfg.model.mode_nms_m
    sums: Dict[str, Dict[str, list]] = {}
    for batch in DataLoader(ds, batch_size=64):
        out = model(batch)
        gt, mask = focal_targets(batch)
        agent = batch[AGENT]
        classes = classify_manoeuvre(gt, mask, agent.hist[agent.focal][:, -1, 3])  # as training.evaluate.score
        loc, logits = out["cand_loc"], out["cand_logits"]
        chosen = {
            "all_candidates": loc,
            "top_k": _pick(loc, logits.topk(min(k, logits.shape[1]), -1).indices),
            "nms": _pick(loc, select_modes(loc, logits, k, gap)),
            "coverage": _pick(loc, select_coverage(loc, logits, k)[0]),
        }
        for policy, pred in chosen.items():
            fde, hit = min_fde(pred, gt, mask), lateral_hit(pred, gt, mask)
            for name, sel in [("all", torch.ones_like(classes, dtype=torch.bool))] + [
                    (c, classes == i) for i, c in enumerate(MANOEUVRES)]:
                keep = sel & mask.any(-1)
                acc = sums.setdefault(name, {}).setdefault(policy, [0.0, 0.0, 0])
                acc[0] += float(fde[keep].sum())
                acc[1] += float(hit[keep].sum())
                acc[2] += int(keep.sum())
    return {name: {policy: {"min_fde": s / max(n, 1), "lateral_hit": h / max(n, 1), "count": n}
                   for policy, (s, h, n) in by_policy.items()} for name, by_policy in sums.items()}


def selection_markdown(result: Dict[str, Dict[str, Dict[str, float]]]) -> str:
    """A table: one row per class, minFDE (m) / lateral hit per policy."""
    lines = ["| class | scenes | " + " | ".join(f"{p}: minFDE / lateral hit" for p in POLICIES) + " |",
             "|---|---|" + "---|" * len(POLICIES)]
    for name in ("all", *MANOEUVRES):
        if name not in result:
            continue
        row = result[name]
        cells = [f"{row[p]['min_fde']:.1f} / {row[p]['lateral_hit']:.3f}" for p in POLICIES]
        lines.append(f"| {name} | {row[POLICIES[0]]['count']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)

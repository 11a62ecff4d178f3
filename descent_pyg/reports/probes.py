"""Probes of what reaches a trained model's motion tokens: lateral mirroring and a linear read-out.

- **Mirror sensitivity**: the relative change of each focal agent's motion token when its history is mirrored
  laterally (y and sin(dyaw) negated), over all focal agents and over those whose history moves > 2 m sideways.
- **Linear read-out**: a ridge regression (2-fold: first half of the scenes to fit, second half to score) from the
  focal motion token to the ground truth's lateral offset at +10 s and +50 s; the correlation on the held-out half
  says how much of the coming turn the history path carries.
"""

from __future__ import annotations

from pathlib import Path
from typing import Dict

import torch
from torch_geometric.loader import DataLoader

from descent_pyg.core.keys import AGENT
from descent_pyg.data.dataset import AmeliaSceneDataset
from descent_pyg.training.evaluate import model_from_checkpoint

_Y, _SIN = 1, 5  # agent.hist columns mirrored laterally
HORIZONS = (10, 50)


@torch.no_grad()
def lateral_probe(checkpoint: Path, data_root: Path, max_scenes: int = 1500, focal: str = "critical",
                  ridge: float = 1.0, split: str = "test") -> Dict[str, float]:
    """Both probes on up to ``max_scenes`` scenes of ``split``; returns the figures as a flat dict."""
    model, cfg = model_from_checkpoint(Path(checkpoint))
    cfg.data.max_scenes_per_split = max_scenes
    ds = AmeliaSceneDataset(cfg, split, data_root=data_root, focal=focal)
    tokens, mirrored, lateral_hist, target, valid = [], [], [], [], []
    for batch in DataLoader(ds, batch_size=128):
        agent = batch[AGENT]
        f = agent.focal
        flipped = agent.hist.clone()
        flipped[..., [_Y, _SIN]] *= -1.0
        tokens.append(model.motion(agent.hist, agent.hist_mask)[f])
        mirrored.append(model.motion(flipped, agent.hist_mask)[f])
        lateral_hist.append(agent.hist[f][..., _Y].abs().amax(-1))
        steps = [h - 1 for h in HORIZONS]
        target.append(agent.fut[f][:, steps, 1])
        valid.append(agent.fut_mask[f][:, steps])
    x, xm = torch.cat(tokens).double(), torch.cat(mirrored).double()
    rel = (xm - x).norm(dim=-1) / x.norm(dim=-1).clamp_min(1e-12)
    sideways = torch.cat(lateral_hist) > 2.0
    out = {"scenes": float(len(x)), "mirror_change_median": float(rel.median()),
           "mirror_change_median_sideways": float(rel[sideways].median()) if bool(sideways.any()) else float("nan"),
           "sideways_scenes": float(sideways.sum())}
    y, m = torch.cat(target).double(), torch.cat(valid)
    half = len(x) // 2
    design = torch.cat([x, torch.ones(len(x), 1, dtype=x.dtype)], 1)
    for j, h in enumerate(HORIZONS):
        fit = torch.arange(half)[m[:half, j]]
        test = torch.arange(half, len(x))[m[half:, j]]
        a = design[fit]
        w = torch.linalg.solve(a.T @ a + ridge * torch.eye(a.shape[1], dtype=x.dtype), a.T @ y[fit, j])
        pred = design[test] @ w
        out[f"readout_corr@{h}s"] = float(torch.corrcoef(torch.stack([pred, y[test, j]]))[0, 1])
    return out

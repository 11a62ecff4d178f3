"""Helpers of the route-decoder tests on real map data: turning focal agents, a small overfit loop, and the
turns an overfit model predicts."""

from __future__ import annotations

from typing import List, Tuple

import torch
from torch import nn
from torch_geometric.data import HeteroData
from torch_geometric.loader import DataLoader

from descent_pyg.core.config import Config
from descent_pyg.core.keys import AGENT
from descent_pyg.losses import compute_losses
from descent_pyg.metrics import last_valid_step, lateral_hit
from descent_pyg.training.run import build_model
from descent_pyg.training.step import focal_targets


def turning_scenes(ds, count: int) -> List[HeteroData]:
    """Up to ``count`` scenes of ``ds`` whose focal agent has >= 40 valid future steps and ends > 50 m to the side."""
    found = []
    for i in range(len(ds)):
        item = ds[i]
        f = int(item[AGENT].focal.nonzero()[0])
        m = item[AGENT].fut_mask[f]
        if int(m.sum()) >= 40 and abs(float(item[AGENT].fut[f][m][-1, 1])) > 50.0:
            found.append(item)
        if len(found) == count:
            break
    return found


def overfit(net: nn.Module, batch: HeteroData, cfg: Config, steps: int, lr: float = 3e-3) -> None:
    """``steps`` Adam steps of the DESCENT loss on one batch."""
    opt = torch.optim.Adam(net.parameters(), lr=lr)
    gt, mask = focal_targets(batch)
    for _ in range(steps):
        losses = compute_losses(net(batch), gt, mask, cfg.loss)
        opt.zero_grad()
        losses["total"].backward()
        opt.step()


def overfit_turn_hits(cfg: Config, turning: List[HeteroData], steps: int = 120) -> Tuple[torch.Tensor, ...]:
    """Train a fresh model of ``cfg`` on the ``turning`` scenes (one batch) and score its turns: per scene, whether
    some mode ends laterally within max(25 m, 30 %) of the ground truth at the last valid step.

    Shapes:
        -> ``(hit [B] bool, gt_y [B], pred_y [B, k])`` (lateral offsets at the last valid step, m).
    """
    torch.manual_seed(0)
    net = build_model(cfg)
    batch = next(iter(DataLoader(turning, batch_size=len(turning))))
    gt, mask = focal_targets(batch)
    overfit(net, batch, cfg, steps)
    net.eval()
    with torch.no_grad():
        loc = net(batch)["loc"][..., :2]  # [B, k, F, 2]
    last = last_valid_step(mask)  # [B]
    rows = torch.arange(len(turning))
    gt_y, pred_y = gt[rows, last, 1], loc[rows, :, last, 1]
    return lateral_hit(loc, gt, mask) == 1.0, gt_y, pred_y

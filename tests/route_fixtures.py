"""Helpers of the route-decoder tests on real map data: turning focal agents, and a small overfit loop."""

from __future__ import annotations

from typing import List

import torch
from torch import nn
from torch_geometric.data import HeteroData

from descent_pyg.core.config import Config
from descent_pyg.core.keys import AGENT
from descent_pyg.losses import compute_losses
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

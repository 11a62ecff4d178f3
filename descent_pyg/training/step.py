"""One forward + loss on a batch; the same function serves training and validation."""

from __future__ import annotations

from typing import Dict, Optional, Sequence

import torch
from torch import nn
from torch_geometric.data import HeteroData

from descent_pyg.core import keys as K
from descent_pyg.core.airports import airport_indices
from descent_pyg.core.config import LossConfig
from descent_pyg.losses import RasterSet, compute_losses


def batch_airport_index(batch: HeteroData, airports: Sequence[str], device: torch.device) -> torch.Tensor:
    """``[B]`` index of each graph's airport in ``airports`` (the order of the raster set)."""
    return torch.tensor(airport_indices(getattr(batch, "airport", None), airports), dtype=torch.long, device=device)


def focal_targets(batch: HeteroData) -> tuple:
    """Focal agents' future ``[B, F, 3]`` and its mask ``[B, F]``, in graph order."""
    agent = batch[K.AGENT]
    return agent.fut[agent.focal], agent.fut_mask[agent.focal]


def forward_losses(
    model: nn.Module,
    batch: HeteroData,
    loss_cfg: LossConfig,
    rasters: Optional[RasterSet],
    airports: Sequence[str],
) -> tuple:
    """Run the model and the DESCENT loss.

    Returns:
        ``(out, losses)``: the model output dict and the loss dict of :func:`compute_losses`.
    """
    out = model(batch)
    target, mask = focal_targets(batch)
    airport_idx = batch_airport_index(batch, airports, target.device) if rasters is not None else None
    losses = compute_losses(out, target, mask, loss_cfg, sdf=rasters, airport_idx=airport_idx)
    return out, losses


def loss_scalars(losses: Dict[str, torch.Tensor]) -> Dict[str, float]:
    """Loss dict -> plain floats for logging."""
    return {k: float(v.detach()) for k, v in losses.items()}

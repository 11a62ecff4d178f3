"""Constant-velocity baseline: extrapolates the focal agent's last observed velocity (x, y and z)."""

from __future__ import annotations

from typing import Dict

import torch
from torch_geometric.data import HeteroData

from descent_pyg.core import keys as K

VELOCITY_WINDOW = 3  # steps over which the last velocity is averaged (damps 1 Hz sensor noise)


def focal_velocity(batch: HeteroData, window: int = VELOCITY_WINDOW) -> torch.Tensor:
    """Focal agents' mean velocity over the last ``window`` history steps, in their own frame.

    Returns:
        ``[B, 3]`` (m/s along x, y; normalised altitude per s along z); zero where too little history.
    """
    agent = batch[K.AGENT]
    hist, mask = agent.hist[agent.focal], agent.hist_mask[agent.focal]  # [B, H, D], [B, H]
    h = hist.shape[1]
    w = min(window, h - 1)
    ok = (mask[:, h - 1] & mask[:, h - 1 - w]).to(hist.dtype)[:, None]
    return ok * (hist[:, h - 1, :3] - hist[:, h - 1 - w, :3]) / w


class ConstantVelocity:
    """Predictor ``batch -> {loc [B, 1, F, 3], logits [B, 1], focal_pos, focal_yaw}``.

    Args:
        fut_len: number of future steps ``F`` (1 s each).
    """

    # Reads only the focal agents' own nodes (``hist``, ``hist_mask``, ``pos``, ``yaw``, ``focal``): a batch of those
    # alone will do (:meth:`~descent_pyg.live.scenes.LiveScenes.focal_agents`).
    focal_only = True

    def __init__(self, fut_len: int = K.FUT_LEN) -> None:
        self.fut_len = fut_len

    def __call__(self, batch: HeteroData) -> Dict[str, torch.Tensor]:
        vel = focal_velocity(batch)  # [B, 3]
        steps = torch.arange(1, self.fut_len + 1, dtype=vel.dtype)
        loc = (vel[:, None, :] * steps[None, :, None])[:, None]  # [B, 1, F, 3]
        agent = batch[K.AGENT]
        return {"loc": loc, "logits": torch.zeros(loc.shape[0], 1), "focal_pos": agent.pos[agent.focal],
                "focal_yaw": agent.yaw[agent.focal]}

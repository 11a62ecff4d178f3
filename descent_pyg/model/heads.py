"""Prediction heads: trajectory means, variances and mode confidences."""

from __future__ import annotations

from typing import Dict, Optional

import torch
import torch.nn.functional as F
from torch import nn

from descent_pyg.model.layers import POS_SCALE_M, SPEED_SCALE_MPS, mlp, reset_module

OUT_DIMS = 3  # x, y (metres, focal frame), z (normalised altitude relative to the focal agent's)


class PredictionHeads(nn.Module):
    """MLPs (hidden ``D`` and ``2D``, ReLU) on each mode token.

    The location head predicts per-step x, y displacements in units of ``SPEED_SCALE_MPS`` x 1 s (so a
    constant output of 1.0 is 10 m/s at Amelia's 1 Hz), accumulated over time into metres, and z as is.
    With ``speed`` given (the velocity anchor), each step also moves ``speed`` m along the focal agent's
    heading (+x of its frame), so the network predicts the deviation from constant velocity.
    Standard deviations are ``softplus(raw) * scale + floor`` per dim
    (same scale; floors ``min_std`` m for x, y and ``min_std_z`` for z), returned squared as variances.

    Args:
        dim: Token width ``D``.
        fut_len: ``F`` future steps.
        min_std: Standard-deviation floor for x and y (metres).
        min_std_z: Standard-deviation floor for z (normalised units).

    Shapes:
        modes ``[B, k, D]`` -> ``{"loc": [B, k, F, 3], "var": [B, k, F, 3], "logits": [B, k]}``.
    """

    def __init__(self, dim: int, fut_len: int, min_std: float, min_std_z: float) -> None:
        super().__init__()
        self.fut_len = fut_len
        self.register_buffer("step", torch.tensor([SPEED_SCALE_MPS, SPEED_SCALE_MPS, 1.0]), persistent=False)
        self.register_buffer("scale", torch.tensor([POS_SCALE_M, POS_SCALE_M, 1.0]), persistent=False)
        self.register_buffer("floor", torch.tensor([min_std, min_std, min_std_z]), persistent=False)
        self.loc = mlp(dim, [dim, 2 * dim], fut_len * OUT_DIMS)
        self.std = mlp(dim, [dim, 2 * dim], fut_len * OUT_DIMS)
        self.conf = mlp(dim, [dim, 2 * dim], 1)
        self.reset_parameters()

    def reset_parameters(self) -> None:
        reset_module(self)

    def forward(self, modes: torch.Tensor, speed: Optional[torch.Tensor] = None) -> Dict[str, torch.Tensor]:
        b, k, _ = modes.shape
        raw_loc = self.loc(modes).view(b, k, self.fut_len, OUT_DIMS) * self.step
        if speed is not None:
            raw_loc = raw_loc + F.pad(speed.view(b, 1, 1, 1), (0, OUT_DIMS - 1))  # + speed m/step along x
        loc = torch.cat([raw_loc[..., :2].cumsum(dim=2), raw_loc[..., 2:]], dim=-1)  # [B, k, F, 3]
        raw = self.std(modes).view(b, k, self.fut_len, OUT_DIMS)
        std = F.softplus(raw) * self.scale + self.floor
        return {"loc": loc, "var": std.square(), "logits": self.conf(modes).squeeze(-1)}

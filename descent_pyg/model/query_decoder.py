"""The paper's decoder: ``k`` learned mode queries (:class:`ModeDecoder`) and GMM heads."""

from __future__ import annotations

from typing import Dict

import torch
from torch import nn
from torch_geometric.data import HeteroData

from descent_pyg.model.decoder import ModeDecoder
from descent_pyg.model.heads import PredictionHeads


class QueryDecoder(nn.Module):
    """DETR-style decoder: learned queries refined against the focal and scene tokens, then the heads.

    Args:
        dim: Token width ``D``.
        heads: Attention heads.
        depth: Decoder layers.
        num_modes: ``k``.
        fut_len: Future steps ``F``.
        min_std, min_std_z: Standard-deviation floors (m; normalised altitude).
        dropout: Dropout probability.
        velocity_anchor: Predict deviations from constant velocity along the focal heading.

    Shapes:
        ``forward(focal [B, D], scene [B, N, D], scene_valid [B, N], data, speed [B])`` ->
        ``loc / var [B, k, F, 3]``, ``logits [B, k]``.
    """

    def __init__(self, dim: int, heads: int, depth: int, num_modes: int, fut_len: int, min_std: float,
                 min_std_z: float, dropout: float, velocity_anchor: bool) -> None:
        super().__init__()
        self.velocity_anchor = velocity_anchor
        self.decoder = ModeDecoder(dim, heads, depth, num_modes, dropout)
        self.heads = PredictionHeads(dim, fut_len, min_std, min_std_z)

    def reset_parameters(self) -> None:
        self.decoder.reset_parameters()
        self.heads.reset_parameters()

    def forward(self, focal: torch.Tensor, scene: torch.Tensor, scene_valid: torch.Tensor, data: HeteroData,
                speed: torch.Tensor) -> Dict[str, torch.Tensor]:
        return self.heads(self.decoder(focal, scene, scene_valid), speed if self.velocity_anchor else None)

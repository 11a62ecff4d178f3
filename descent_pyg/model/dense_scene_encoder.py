"""Dense scene encoder: full self-attention over all tokens of each scene (latency reference)."""

from __future__ import annotations

from typing import Dict, Sequence

import torch
from torch import nn
from torch_geometric.data import HeteroData

from descent_pyg.core.keys import AGENT, SEGMENT
from descent_pyg.model.layers import AttentionBlock, FeedForward, reset_module
from descent_pyg.model.tokens import scene_tokens


class DenseSceneEncoder(nn.Module):
    """Pre-LN transformer blocks over the padded agent + segment tokens of each scene.

    Same block shape as :class:`~descent_pyg.model.scene_encoder.SceneEncoder` (attention, then a
    per-node-type feed-forward), but every token attends to every token of its scene and no edge
    features are used: relative geometry enters only through the focal-relative positional embedding.

    Args:
        dim: Token width ``D``.
        heads: Attention heads.
        layers: Number of layers.
        dropout: Dropout probability.
        output_types: Accepted for interface parity with ``SceneEncoder``; all tokens are updated.

    Shapes:
        x_dict ``{agent: [A, D], segment: [S, D]}`` -> same shapes.
    """

    def __init__(
        self, dim: int, heads: int, layers: int, dropout: float, output_types: Sequence[str] = (AGENT, SEGMENT)
    ) -> None:
        super().__init__()
        self.output_types = tuple(output_types)
        self.attn = nn.ModuleList(AttentionBlock(dim, heads, dropout) for _ in range(layers))
        self.ffns = nn.ModuleList(
            nn.ModuleDict({nt: FeedForward(dim, dropout) for nt in (AGENT, SEGMENT)}) for _ in range(layers)
        )
        self.reset_parameters()

    def reset_parameters(self) -> None:
        reset_module(self)

    def forward(self, x_dict: Dict[str, torch.Tensor], data: HeteroData) -> Dict[str, torch.Tensor]:
        num_agents = x_dict[AGENT].shape[0]
        dense, valid, order = scene_tokens(x_dict[AGENT], x_dict[SEGMENT], data)  # [B, N, D], [B, N]
        inverse = torch.empty_like(order)
        inverse[order] = torch.arange(order.numel(), device=order.device)
        # Scenes always hold their focal agent, so no padding row is fully masked.
        for attn, ffns in zip(self.attn, self.ffns):
            flat = attn(dense, key_padding_mask=~valid)[valid][inverse]  # [A + S, D] in node order
            flat = torch.cat([ffns[AGENT](flat[:num_agents]), ffns[SEGMENT](flat[num_agents:])])
            dense = dense.new_zeros(dense.shape)
            dense[valid] = flat[order]
        flat = dense[valid][inverse]
        return {AGENT: flat[:num_agents], SEGMENT: flat[num_agents:]}

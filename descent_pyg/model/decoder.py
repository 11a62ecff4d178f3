"""DETR-style multimodal decoder: learnable mode queries with factorized attention."""

from __future__ import annotations

from typing import Optional

import torch
from torch import nn

from descent_pyg.model.layers import AttentionBlock, FeedForward, guard_padding


class ModeDecoder(nn.Module):
    """``k`` learnable mode queries refined by ``depth`` factorized layers.

    Each layer: cross-attention to the focal agent's token, cross-attention to the scene tokens of
    the same scene (agents + segments, padded), self-attention among the modes, feed-forward.
    All blocks are pre-LN residual. The queries start as ``mode_query + focal token``.

    Args:
        dim: Token width ``D``.
        heads: Attention heads.
        depth: Number of decoder layers.
        num_modes: ``k``.
        dropout: Dropout probability.

    Shapes:
        focal ``[B, D]``, scene ``[B, N, D]``, scene_valid ``[B, N]`` bool, extra ``[B, k, D]`` -> ``[B, k, D]``.
    """

    def __init__(self, dim: int, heads: int, depth: int, num_modes: int, dropout: float) -> None:
        super().__init__()
        self.queries = nn.Parameter(torch.empty(num_modes, dim))
        self.to_focal = nn.ModuleList(AttentionBlock(dim, heads, dropout, cross=True) for _ in range(depth))
        self.to_scene = nn.ModuleList(AttentionBlock(dim, heads, dropout, cross=True) for _ in range(depth))
        self.modes = nn.ModuleList(AttentionBlock(dim, heads, dropout) for _ in range(depth))
        self.ffns = nn.ModuleList(FeedForward(dim, dropout) for _ in range(depth))
        self.norm = nn.LayerNorm(dim)
        self.reset_parameters()

    def reset_parameters(self) -> None:
        nn.init.normal_(self.queries, std=0.02)
        for block in (*self.to_focal, *self.to_scene, *self.modes, *self.ffns):
            block.reset_parameters()
        self.norm.reset_parameters()

    def forward(self, focal: torch.Tensor, scene: torch.Tensor, scene_valid: torch.Tensor,
                extra: Optional[torch.Tensor] = None) -> torch.Tensor:
        q = self.queries.unsqueeze(0) + focal.unsqueeze(1)  # [B, k, D]
        if extra is not None:
            q = q + extra
        memory = focal.unsqueeze(1)  # [B, 1, D]
        pad = guard_padding(~scene_valid)
        for to_focal, to_scene, modes, ffn in zip(self.to_focal, self.to_scene, self.modes, self.ffns):
            q = to_focal(q, memory)
            q = to_scene(q, scene, key_padding_mask=pad)
            q = ffn(modes(q))
        return self.norm(q)

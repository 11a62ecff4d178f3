"""Motion encoder: one token per agent from its history (self-attention along time)."""

from __future__ import annotations

import torch
from torch import nn

from descent_pyg.model.layers import POS_SCALE_M, SPEED_SCALE_MPS, AttentionBlock, FeedForward, guard_padding

# Columns of ``agent.hist`` (see ``core.keys``): x, y, z, speed, cos dyaw, sin dyaw[, interp].
_X, _Y, _SPEED = 0, 1, 3


class MotionEncoder(nn.Module):
    """Linear projection + learned time embedding, pre-LN transformer blocks over time, pooled.

    Each step is described by its features (x/y divided by ``POS_SCALE_M``, speed by ``SPEED_SCALE_MPS``)
    and by its displacement from the previous step (x, y divided by ``SPEED_SCALE_MPS`` x 1 s; zero at the
    first step and next to absent steps), as Forecast-MAE and QCNet feed motion: a lateral drift of a few
    metres over the history is a few tenths in the displacements, where it is a few hundredths in the
    positions. The token is the masked mean over time plus the last step's token (the present, which has
    attended to the whole history). Agents with no valid history step get a zero token (their attention
    rows are guarded).

    Args:
        hist_dim: ``D_hist`` (6, or 7 with the interp flag).
        hist_len: ``H`` history steps.
        dim: Output width ``D``.
        heads: Attention heads.
        layers: Number of time self-attention blocks.
        dropout: Dropout probability.

    Shapes:
        hist ``[A, H, D_hist]``, hist_mask ``[A, H]`` bool (True = valid) -> ``[A, D]``.
    """

    def __init__(self, hist_dim: int, hist_len: int, dim: int, heads: int, layers: int, dropout: float) -> None:
        super().__init__()
        scale = torch.ones(hist_dim)
        scale[[_X, _Y]] = POS_SCALE_M
        scale[_SPEED] = SPEED_SCALE_MPS
        self.register_buffer("scale", scale, persistent=False)
        self.proj = nn.Linear(hist_dim + 2, dim)
        self.time_emb = nn.Parameter(torch.empty(hist_len, dim))
        self.attn = nn.ModuleList(AttentionBlock(dim, heads, dropout) for _ in range(layers))
        self.ffn = nn.ModuleList(FeedForward(dim, dropout) for _ in range(layers))
        self.norm = nn.LayerNorm(dim)
        self.reset_parameters()

    def reset_parameters(self) -> None:
        self.proj.reset_parameters()
        nn.init.normal_(self.time_emb, std=0.02)
        for block in (*self.attn, *self.ffn):
            block.reset_parameters()
        self.norm.reset_parameters()

    def forward(self, hist: torch.Tensor, hist_mask: torch.Tensor) -> torch.Tensor:
        x = self.proj(torch.cat([hist / self.scale, step_displacements(hist, hist_mask)], -1)) + self.time_emb
        pad = guard_padding(~hist_mask)  # x: [A, H, D]
        for attn, ffn in zip(self.attn, self.ffn):
            x = ffn(attn(x, key_padding_mask=pad))
        x = self.norm(x)
        w = hist_mask.unsqueeze(-1).to(x.dtype)  # [A, H, 1]
        mean = (x * w).sum(1) / w.sum(1).clamp_min(1.0)
        return mean + x[:, -1] * w[:, -1]  # [A, D]; zero for agents without history


def step_displacements(hist: torch.Tensor, hist_mask: torch.Tensor) -> torch.Tensor:
    """Per-step x, y displacement in units of ``SPEED_SCALE_MPS`` x 1 s (0 where a step or its predecessor is absent).

    Shapes:
        hist ``[A, H, D_hist]``, hist_mask ``[A, H]`` -> ``[A, H, 2]``.
    """
    xy = hist[..., [_X, _Y]]
    step = torch.zeros_like(xy)
    step[:, 1:] = (xy[:, 1:] - xy[:, :-1]) * (hist_mask[:, 1:] & hist_mask[:, :-1]).unsqueeze(-1)
    return step / SPEED_SCALE_MPS


def focal_speed(hist: torch.Tensor, hist_mask: torch.Tensor, focal: torch.Tensor) -> torch.Tensor:
    """Speed (m/s) of each focal agent at the last history step (0 where that step is invalid).

    Shapes:
        hist ``[A, H, D_hist]``, hist_mask ``[A, H]``, focal ``[B]`` long -> ``[B]``.
    """
    last = hist[focal, -1, _SPEED]
    return torch.where(hist_mask[focal, -1], last, torch.zeros_like(last))

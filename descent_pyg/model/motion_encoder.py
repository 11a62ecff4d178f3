"""Motion encoder: one token per agent from its history (self-attention along time)."""

from __future__ import annotations

import torch
from torch import nn

from descent_pyg.model.layers import (POS_SCALE_M, SPEED_SCALE_MPS, AttentionBlock, FeedForward, guard_padding, mlp,
                                      reset_module)

# Columns of ``agent.hist`` (see ``core.keys``): x, y, z, speed, cos dyaw, sin dyaw[, interp].
_X, _Y, _SPEED = 0, 1, 3
LATERAL_SCALE_M = 10.0  # the flat-history branch sees y in tens of metres (a few metres of drift -> tenths)


class MotionEncoder(nn.Module):
    """Linear projection + learned time embedding, pre-LN transformer blocks over time, pooled.

    Each step is described by its features (x/y divided by ``POS_SCALE_M``, speed by ``SPEED_SCALE_MPS``)
    and by its displacement from the previous step (x, y divided by ``SPEED_SCALE_MPS`` x 1 s; zero at the
    first step and next to absent steps), as Forecast-MAE and QCNet feed motion: a lateral drift of a few
    metres over the history is a few tenths in the displacements, where it is a few hundredths in the
    positions. The token is the masked mean over time plus the last step's token (the present, which has
    attended to the whole history). Agents with no valid history step get a zero token (their attention
    rows are guarded).

    With ``flat_history`` an MLP over the whole flattened history (features, displacements, lateral position
    in tens of metres and the validity mask) is added to the token: a direct path for the lateral drift that
    a plain MLP on these features reads well (an MLP probe: correlation 0.69 with the lateral offset at 10 s)
    and that the attention-and-pooling path passes on only weakly.

    In evaluation each distinct history is encoded once (as the segment encoder does with point sets): a
    live tick holds every agent once per focal agent's scene.

    Args:
        hist_dim: ``D_hist`` (6, or 7 with the interp flag).
        hist_len: ``H`` history steps.
        dim: Output width ``D``.
        heads: Attention heads.
        layers: Number of time self-attention blocks.
        dropout: Dropout probability.
        flat_history: Add the flat-history MLP branch.

    Shapes:
        hist ``[A, H, D_hist]``, hist_mask ``[A, H]`` bool (True = valid) -> ``[A, D]``.
    """

    def __init__(self, hist_dim: int, hist_len: int, dim: int, heads: int, layers: int, dropout: float,
                 flat_history: bool = False) -> None:
        super().__init__()
        self.flat = mlp(hist_len * (hist_dim + 4), [2 * dim], dim) if flat_history else None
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
        if self.flat is not None:
            reset_module(self.flat)

    def forward(self, hist: torch.Tensor, hist_mask: torch.Tensor) -> torch.Tensor:
        if self.training or hist.shape[0] < 2 or hist.requires_grad:
            return self.encode(hist, hist_mask)
        # Evaluation: an agent's token depends only on its own history, and a batch of one second's scenes
        # (a live tick: one scene per focal agent, all with the same agents) repeats every history, so each
        # distinct history is encoded once and gathered back (the same tokens).
        packed = torch.cat([hist, hist_mask.unsqueeze(-1).to(hist.dtype)], -1).flatten(1)  # [A, H * (D_hist + 1)]
        distinct, inverse = torch.unique(packed, dim=0, return_inverse=True)  # [U, ...], [A]
        if distinct.shape[0] == hist.shape[0]:
            return self.encode(hist, hist_mask)
        distinct = distinct.view(-1, *hist.shape[1:-1], hist.shape[-1] + 1)
        return self.encode(distinct[..., :-1], distinct[..., -1] > 0.5)[inverse]

    def encode(self, hist: torch.Tensor, hist_mask: torch.Tensor) -> torch.Tensor:
        """The encoder on every row (no de-duplication); shapes as :meth:`forward`."""
        steps = step_displacements(hist, hist_mask)
        feats = torch.cat([hist / self.scale, steps], -1)  # [A, H, D_hist + 2]
        x = self.proj(feats) + self.time_emb
        pad = guard_padding(~hist_mask)  # x: [A, H, D]
        for attn, ffn in zip(self.attn, self.ffn):
            x = ffn(attn(x, key_padding_mask=pad))
        x = self.norm(x)
        w = hist_mask.unsqueeze(-1).to(x.dtype)  # [A, H, 1]
        mean = (x * w).sum(1) / w.sum(1).clamp_min(1.0)
        token = mean + x[:, -1] * w[:, -1]  # [A, D]; zero for agents without history
        if self.flat is not None:
            lateral = hist[..., _Y:_Y + 1] / LATERAL_SCALE_M
            flat = torch.cat([feats, lateral, hist_mask.unsqueeze(-1).to(feats.dtype)], -1) * w  # [A, H, D_hist + 4]
            token = token + self.flat(flat.flatten(1)) * w.amax(1)  # still zero without history
        return token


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

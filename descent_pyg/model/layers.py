"""Building blocks shared by the DESCENT modules: scales, MLPs and pre-LN attention blocks."""

from __future__ import annotations

from typing import Optional, Sequence

import torch
import torch.nn.functional as F
from torch import nn

# Metres per network unit for every position fed to or predicted by the network (x, y).
POS_SCALE_M = 100.0
# Metres per second per network unit for speeds fed to the network.
SPEED_SCALE_MPS = 10.0
# Hidden width factor of every feed-forward block (2 gives 3.2M parameters with the paper's settings).
FFN_EXPANSION = 2


def mlp(in_dim: int, hidden: Sequence[int], out_dim: int, norm: bool = False) -> nn.Sequential:
    """Linear layers with ReLU between them (optionally LayerNorm before each ReLU).

    Shapes:
        ``[..., in_dim]`` -> ``[..., out_dim]``.
    """
    layers = []
    dims = [in_dim, *hidden]
    for a, b in zip(dims[:-1], dims[1:]):
        layers.append(nn.Linear(a, b))
        if norm:
            layers.append(nn.LayerNorm(b))
        layers.append(nn.ReLU(inplace=True))
    layers.append(nn.Linear(dims[-1], out_dim))
    return nn.Sequential(*layers)


def reset_module(module: nn.Module) -> None:
    """Call ``reset_parameters`` on every sub-module that has one."""
    for child in module.modules():
        if child is not module and hasattr(child, "reset_parameters"):
            child.reset_parameters()


class FeedForward(nn.Module):
    """Pre-LN residual feed-forward block: ``x + Dropout(W2 ReLU(W1 LN(x)))``.

    Args:
        dim: Token width ``D``.
        dropout: Dropout probability.
        expansion: Hidden width factor.

    Shapes:
        ``[..., D]`` -> ``[..., D]``.
    """

    def __init__(self, dim: int, dropout: float, expansion: int = FFN_EXPANSION) -> None:
        super().__init__()
        self.norm = nn.LayerNorm(dim)
        self.net = nn.Sequential(
            nn.Linear(dim, expansion * dim), nn.ReLU(inplace=True), nn.Dropout(dropout), nn.Linear(expansion * dim, dim)
        )
        self.drop = nn.Dropout(dropout)

    def reset_parameters(self) -> None:
        reset_module(self)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.drop(self.net(self.norm(x)))


class AttentionBlock(nn.Module):
    """Pre-LN residual multi-head attention: ``q + Dropout(MHA(LN(q), LN(kv), LN(kv)))``.

    Self-attention when ``kv`` is ``None`` (then build with ``cross=False``, which drops the key/value
    norm so that no parameter goes unused). ``key_padding_mask`` is True at keys to ignore; callers
    guarantee at least one valid key per query row (see :func:`guard_padding`).

    The weights are those of an ``nn.MultiheadAttention`` (its state-dict keys), applied through
    ``F.scaled_dot_product_attention``: the same attention, and on CPU about twice as fast as the module's
    own cross-attention path (which the decoder's scene and focal cross-attention take).

    Args:
        dim: Token width ``D``.
        heads: Attention heads (must divide ``D``).
        dropout: Dropout probability.
        cross: Whether the block attends to a separate ``kv`` sequence.

    Shapes:
        q ``[B, Q, D]``, kv ``[B, K, D]``, key_padding_mask ``[B, K]`` -> ``[B, Q, D]``.
    """

    def __init__(self, dim: int, heads: int, dropout: float, cross: bool = False) -> None:
        super().__init__()
        self.norm_q = nn.LayerNorm(dim)
        self.norm_kv = nn.LayerNorm(dim) if cross else None
        self.attn = nn.MultiheadAttention(dim, heads, dropout=dropout, batch_first=True)
        self.drop = nn.Dropout(dropout)

    def reset_parameters(self) -> None:
        self.norm_q.reset_parameters()
        if self.norm_kv is not None:
            self.norm_kv.reset_parameters()
        self.attn._reset_parameters()

    def forward(
        self, q: torch.Tensor, kv: Optional[torch.Tensor] = None, key_padding_mask: Optional[torch.Tensor] = None
    ) -> torch.Tensor:
        qn = self.norm_q(q)
        if (kv is None) == (self.norm_kv is not None):
            raise ValueError("AttentionBlock: pass kv exactly when built with cross=True")
        kvn = qn if kv is None else self.norm_kv(kv)
        return q + self.drop(self._attend(qn, kvn, key_padding_mask))

    def _attend(self, q: torch.Tensor, kv: torch.Tensor, key_padding_mask: Optional[torch.Tensor]) -> torch.Tensor:
        """Multi-head attention with ``self.attn``'s projections. ``[B, Q, D]``, ``[B, K, D]`` -> ``[B, Q, D]``."""
        mha = self.attn
        d, h = mha.embed_dim, mha.num_heads
        w, b = mha.in_proj_weight, mha.in_proj_bias
        bsz, lq, lk = q.shape[0], q.shape[1], kv.shape[1]
        if kv is q:
            query, key, value = F.linear(q, w, b).chunk(3, dim=-1)
        else:
            query = F.linear(q, w[:d], b[:d])
            key, value = F.linear(kv, w[d:], b[d:]).chunk(2, dim=-1)

        def heads(x: torch.Tensor, length: int) -> torch.Tensor:
            return x.reshape(bsz, length, h, d // h).transpose(1, 2)  # [B, h, L, D/h]

        mask = None if key_padding_mask is None else ~key_padding_mask[:, None, None, :]  # True = attend
        out = F.scaled_dot_product_attention(heads(query, lq), heads(key, lk), heads(value, lk), attn_mask=mask,
                                             dropout_p=mha.dropout if self.training else 0.0)
        return mha.out_proj(out.transpose(1, 2).reshape(bsz, lq, d))


def guard_padding(key_padding_mask: torch.Tensor) -> torch.Tensor:
    """Unmask every key of rows that are fully masked, so attention stays finite.

    The outputs of such rows carry no information and must be ignored (or zeroed) by the caller.

    Shapes:
        ``[B, K]`` bool (True = ignore) -> ``[B, K]``.
    """
    empty = key_padding_mask.all(dim=-1, keepdim=True)
    return key_padding_mask & ~empty

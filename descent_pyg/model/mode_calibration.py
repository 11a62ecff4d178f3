"""Post-hoc calibration of the mode confidences, per speed class of the focal agent.

Guo et al. (2017) calibrate a classifier after training by dividing its logits by a temperature fitted on held-out
data. Here each class of the focal agent's current speed has a temperature ``T`` and a bias ``b`` toward the modes
that travel less, so mode ``j`` gets the logit

    ``logit_j / T + b * s_j``,   ``s_j = -log(1 + d_j / DISTANCE_SCALE_M)``,

with ``d_j`` the distance of the mode's end point (the last horizon step) from the present position. The bias is a
Platt-style correction with one feature of the mode: the network over-predicts that a standing aircraft sets off
(docs/decisions.md, "Calibrated mode probabilities"), which a temperature alone cannot undo. The classes are
bands of the current speed because the miscalibration differs by motion. The modes themselves, and so every
displacement metric, are unchanged; only their probabilities (and possibly their order) move.

The parameters live in buffers, so a checkpoint carries them; they are the identity (``T = 1``, ``b = 0``) until
:mod:`descent_pyg.training.calibration` fits them, and they apply in eval mode only, so training never sees them.
"""

from __future__ import annotations

from typing import Sequence

import torch
from torch import nn

DISTANCE_SCALE_M = 10.0
DEFAULT_SPEED_EDGES_MPS = (1.0, 15.0)  # standing, taxi and runway speeds (``descent calibrate``'s default)


def shortness(loc: torch.Tensor) -> torch.Tensor:
    """The bias feature ``s`` of each mode: ``-log(1 + d / DISTANCE_SCALE_M)`` of its end point's distance ``d``
    from the present position (the focal frame's origin).

    Shapes:
        loc ``[B, k, F, >=2]`` (focal frame, metres) -> ``[B, k]``.
    """
    return -torch.log1p(loc[:, :, -1, :2].norm(dim=-1) / DISTANCE_SCALE_M)


def calibrated_logits(logits: torch.Tensor, short: torch.Tensor, temperature: torch.Tensor,
                      bias: torch.Tensor) -> torch.Tensor:
    """``logits / T + b * s``, the formula of the module docstring.

    Shapes:
        logits, short ``[N, k]``; temperature, bias ``[N]`` or scalars -> ``[N, k]``.
    """
    t = temperature.unsqueeze(-1) if temperature.dim() else temperature
    b = bias.unsqueeze(-1) if bias.dim() else bias
    return logits / t + b * short


class ModeCalibration(nn.Module):
    """Calibrates mode logits by the focal agent's speed class (eval mode only; see the module docstring).

    Args:
        speed_edges_mps: ascending class edges in m/s; ``C = len(edges) + 1`` classes, class ``c`` holds
            speeds in ``[edges[c-1], edges[c])``.

    Shapes:
        ``forward(logits [B, k], speed [B], loc [B, k, F, 3])`` -> ``[B, k]``.
    """

    def __init__(self, speed_edges_mps: Sequence[float]) -> None:
        super().__init__()
        edges = torch.as_tensor([float(e) for e in speed_edges_mps], dtype=torch.float32)
        if edges.numel() and not bool((edges[1:] > edges[:-1]).all()):
            raise ValueError(f"speed edges must be ascending, got {list(speed_edges_mps)}")
        self.register_buffer("speed_edges_mps", edges)
        self.register_buffer("temperature", torch.ones(edges.numel() + 1))
        self.register_buffer("distance_bias", torch.zeros(edges.numel() + 1))

    @property
    def num_classes(self) -> int:
        return int(self.temperature.numel())

    def reset(self) -> None:
        """Back to the identity (``T = 1``, ``b = 0``)."""
        self.temperature.fill_(1.0)
        self.distance_bias.zero_()

    def speed_class(self, speed: torch.Tensor) -> torch.Tensor:
        """``[B]`` m/s -> ``[B]`` long class index."""
        return torch.bucketize(speed.to(self.speed_edges_mps.dtype), self.speed_edges_mps, right=True)

    def forward(self, logits: torch.Tensor, speed: torch.Tensor, loc: torch.Tensor) -> torch.Tensor:
        if self.training:
            return logits
        cls = self.speed_class(speed)
        return calibrated_logits(logits, shortness(loc.detach()).to(logits.dtype),
                                 self.temperature[cls].to(logits.dtype), self.distance_bias[cls].to(logits.dtype))

    def extra_repr(self) -> str:
        return (f"speed_edges_mps={self.speed_edges_mps.tolist()}, "
                f"temperature={[round(t, 3) for t in self.temperature.tolist()]}, "
                f"distance_bias={[round(b, 3) for b in self.distance_bias.tolist()]}")

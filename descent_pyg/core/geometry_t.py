"""Planar geometry on torch tensors: the differentiable counterparts of :mod:`descent_pyg.core.geometry`.

Same frames and conventions (x north, y east, ``yaw = atan2(dy, dx)``); imported by the model, losses,
metrics and training, never by the data-only commands.
"""

from __future__ import annotations

import torch

from descent_pyg.core.keys import LATERAL_HIT_FRACTION, LATERAL_HIT_MIN_M


def wrap_angle_t(a: torch.Tensor) -> torch.Tensor:
    """Torch version of :func:`descent_pyg.core.geometry.wrap_angle`."""
    return torch.remainder(a + torch.pi, 2 * torch.pi) - torch.pi


def to_local_t(points: torch.Tensor, origin: torch.Tensor, yaw: torch.Tensor) -> torch.Tensor:
    """Torch version of :func:`descent_pyg.core.geometry.to_local` (same shapes)."""
    d = points - origin.unsqueeze(-2)
    c, s = torch.cos(yaw).unsqueeze(-1), torch.sin(yaw).unsqueeze(-1)
    return torch.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], dim=-1)


def to_world_t(points: torch.Tensor, origin: torch.Tensor, yaw: torch.Tensor) -> torch.Tensor:
    """Torch version of :func:`descent_pyg.core.geometry.to_world` (same shapes)."""
    c, s = torch.cos(yaw).unsqueeze(-1), torch.sin(yaw).unsqueeze(-1)
    x = c * points[..., 0] - s * points[..., 1]
    y = s * points[..., 0] + c * points[..., 1]
    return torch.stack([x, y], dim=-1) + origin.unsqueeze(-2)


def relative_pose_t(
    src_pos: torch.Tensor, src_yaw: torch.Tensor, dst_pos: torch.Tensor, dst_yaw: torch.Tensor
) -> torch.Tensor:
    """Relative pose of ``src`` seen from ``dst`` (QCNet-style edge features).

    Shapes:
        src_pos, dst_pos ``[E, 2]``; src_yaw, dst_yaw ``[E]`` -> ``[E, 4]`` =
        (distance, cos bearing, sin bearing, heading difference wrapped), bearing in dst's frame.
    """
    d = src_pos - dst_pos
    dist = torch.linalg.norm(d, dim=-1)
    bearing = wrap_angle_t(torch.atan2(d[:, 1], d[:, 0]) - dst_yaw)
    return torch.stack([dist, torch.cos(bearing), torch.sin(bearing), wrap_angle_t(src_yaw - dst_yaw)], dim=-1)


def bilinear_lookup(grid: torch.Tensor, origin: torch.Tensor, resolution: float, xy: torch.Tensor) -> torch.Tensor:
    """Differentiable bilinear lookup in a raster (e.g. the map's signed/unsigned distance field).

    Cell ``[i, j]`` of ``grid`` holds the value at world point ``origin + (i, j) * resolution``
    (i along x = north, j along y = east). Points outside the raster are clamped to its border.

    Args:
        grid: ``[H, W]`` raster.
        origin: ``[2]`` world coordinates (m) of cell ``[0, 0]``.
        resolution: cell size in metres.
        xy: ``[..., 2]`` query points in the same world frame.

    Returns:
        ``[...]`` interpolated values; gradients flow to ``xy`` (and ``grid``).
    """
    h, w = grid.shape
    u = ((xy[..., 0] - origin[0]) / resolution).clamp(0, h - 1)
    v = ((xy[..., 1] - origin[1]) / resolution).clamp(0, w - 1)
    i0 = u.detach().floor().clamp(max=h - 2).long() if h > 1 else torch.zeros_like(u, dtype=torch.long)
    j0 = v.detach().floor().clamp(max=w - 2).long() if w > 1 else torch.zeros_like(v, dtype=torch.long)
    i1 = (i0 + 1).clamp(max=h - 1)
    j1 = (j0 + 1).clamp(max=w - 1)
    fu = u - i0
    fv = v - j0
    g00, g01, g10, g11 = grid[i0, j0], grid[i0, j1], grid[i1, j0], grid[i1, j1]
    return (1 - fu) * ((1 - fv) * g00 + fv * g01) + fu * ((1 - fv) * g10 + fv * g11)


def lateral_tolerance(y: torch.Tensor) -> torch.Tensor:
    """How far (m) a mode's lateral offset may be from a ground truth's ``y`` (focal frame, m) and still hit it:
    ``max(LATERAL_HIT_MIN_M, LATERAL_HIT_FRACTION * |y|)``. Same shape as ``y``."""
    return torch.clamp(LATERAL_HIT_FRACTION * y.abs(), min=LATERAL_HIT_MIN_M)

"""Planar geometry shared by every layer (numpy and torch).

Angles are yaws in the internal frame (x north, y east): ``yaw = atan2(dy, dx)`` equals the compass
heading in radians. A *local frame* at pose ``(origin, yaw)`` has +x along the heading.
"""

from __future__ import annotations

import numpy as np
import torch

from descent_pyg.core.keys import LATERAL_HIT_FRACTION, LATERAL_HIT_MIN_M


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Wrap radians to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def wrap_angle_t(a: torch.Tensor) -> torch.Tensor:
    """Torch version of :func:`wrap_angle`."""
    return torch.remainder(a + torch.pi, 2 * torch.pi) - torch.pi


def rotation_matrices(yaw: np.ndarray) -> np.ndarray:
    """``[..., 2, 2]`` matrices R with R @ v rotating v by +yaw."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def to_local(points: np.ndarray, origin: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """World points into local frames.

    Shapes:
        points ``[..., P, 2]``, origin ``[..., 2]``, yaw ``[...]`` -> ``[..., P, 2]``.
    """
    d = points - origin[..., None, :]
    c, s = np.cos(yaw)[..., None], np.sin(yaw)[..., None]
    return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], axis=-1)


def to_world(points: np.ndarray, origin: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """Inverse of :func:`to_local` (same shapes)."""
    c, s = np.cos(yaw)[..., None], np.sin(yaw)[..., None]
    x = c * points[..., 0] - s * points[..., 1]
    y = s * points[..., 0] + c * points[..., 1]
    return np.stack([x, y], axis=-1) + origin[..., None, :]


def to_local_t(points: torch.Tensor, origin: torch.Tensor, yaw: torch.Tensor) -> torch.Tensor:
    """Torch version of :func:`to_local` (same shapes)."""
    d = points - origin.unsqueeze(-2)
    c, s = torch.cos(yaw).unsqueeze(-1), torch.sin(yaw).unsqueeze(-1)
    return torch.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], dim=-1)


def to_world_t(points: torch.Tensor, origin: torch.Tensor, yaw: torch.Tensor) -> torch.Tensor:
    """Torch version of :func:`to_world` (same shapes)."""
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


def point_segment_distance(points: np.ndarray, seg_a: np.ndarray, seg_b: np.ndarray) -> np.ndarray:
    """Distance from points to line segments, pairwise broadcast.

    Shapes:
        points ``[..., 2]``, seg_a/seg_b ``[..., 2]`` (broadcastable) -> ``[...]``.
    """
    ab = seg_b - seg_a
    return piece_distance(points, seg_a, ab, np.maximum(ab[..., 0] * ab[..., 0] + ab[..., 1] * ab[..., 1], 1e-12))


def piece_distance(points: np.ndarray, start: np.ndarray, vec: np.ndarray, norm2: np.ndarray) -> np.ndarray:
    """Distance from points to line segments given as start, vector and squared length (at least 1e-12).

    For callers that measure many points against fixed segments and precompute ``vec`` and ``norm2``
    once. The two-component sums are written out: a numpy reduction over a length-2 axis is several
    times slower, and the result is bit for bit that of the reduction.

    Shapes:
        points, start, vec ``[..., 2]`` and norm2 ``[...]`` (broadcastable) -> ``[...]``.
    """
    px, py, sx, sy, vx, vy = points[..., 0], points[..., 1], start[..., 0], start[..., 1], vec[..., 0], vec[..., 1]
    t = np.clip(((px - sx) * vx + (py - sy) * vy) / norm2, 0.0, 1.0)
    dx, dy = px - (sx + t * vx), py - (sy + t * vy)
    return np.sqrt(dx * dx + dy * dy)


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


def relative_pose(src_pos: np.ndarray, src_yaw: np.ndarray, dst_pos: np.ndarray, dst_yaw: np.ndarray) -> np.ndarray:
    """Numpy version of :func:`relative_pose_t`: ``[E, 4]`` float32 edge features."""
    d = src_pos - dst_pos
    bearing = wrap_angle(np.arctan2(d[:, 1], d[:, 0]) - dst_yaw)
    out = np.stack([np.hypot(d[:, 0], d[:, 1]), np.cos(bearing), np.sin(bearing), wrap_angle(src_yaw - dst_yaw)], axis=-1)
    return out.astype(np.float32)


def lateral_tolerance(y: torch.Tensor) -> torch.Tensor:
    """How far (m) a mode's lateral offset may be from a ground truth's ``y`` (focal frame, m) and still hit it:
    ``max(LATERAL_HIT_MIN_M, LATERAL_HIT_FRACTION * |y|)``. Same shape as ``y``."""
    return torch.clamp(LATERAL_HIT_FRACTION * y.abs(), min=LATERAL_HIT_MIN_M)

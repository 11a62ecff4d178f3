"""Planar geometry shared by every layer (numpy; the torch versions are in :mod:`descent_pyg.core.geometry_t`).

Angles are yaws in the internal frame (x north, y east): ``yaw = atan2(dy, dx)`` equals the compass
heading in radians. A *local frame* at pose ``(origin, yaw)`` has +x along the heading.
"""

from __future__ import annotations

import numpy as np





def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Wrap radians to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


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


def relative_pose(src_pos: np.ndarray, src_yaw: np.ndarray, dst_pos: np.ndarray, dst_yaw: np.ndarray) -> np.ndarray:
    """Numpy version of :func:`descent_pyg.core.geometry_t.relative_pose_t`: ``[E, 4]`` float32 edge features."""
    d = src_pos - dst_pos
    bearing = wrap_angle(np.arctan2(d[:, 1], d[:, 0]) - dst_yaw)
    out = np.stack([np.hypot(d[:, 0], d[:, 1]), np.cos(bearing), np.sin(bearing), wrap_angle(src_yaw - dst_yaw)], axis=-1)
    return out.astype(np.float32)

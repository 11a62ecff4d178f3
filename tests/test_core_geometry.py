"""core.geometry: the written-out segment distance against the textbook vector form."""

import numpy as np

from descent_pyg.core.geometry import piece_distance, point_segment_distance


def _reference(points: np.ndarray, seg_a: np.ndarray, seg_b: np.ndarray) -> np.ndarray:
    """Projection clamped to the segment, with numpy reductions (the form the simulator was first built on)."""
    ab = seg_b - seg_a
    t = np.clip(((points - seg_a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-12), 0.0, 1.0)
    return np.linalg.norm(points - (seg_a + t[..., None] * ab), axis=-1)


def test_point_segment_distance_bitwise_equals_reference() -> None:
    rng = np.random.default_rng(0)
    pts = rng.normal(0, 500, (300, 1, 2))
    a, b = rng.normal(0, 500, (1, 40, 2)), rng.normal(0, 500, (1, 40, 2))
    b[0, :5] = a[0, :5]  # zero-length segments
    pts[:10, 0] = a[0, :10]  # points on an end point
    assert np.array_equal(point_segment_distance(pts, a, b), _reference(pts, a, b))


def test_piece_distance_known_values() -> None:
    start, vec = np.array([[0.0, 0.0]]), np.array([[10.0, 0.0]])
    norm2 = np.array([100.0])
    pts = np.array([[5.0, 3.0], [-4.0, 3.0], [13.0, -4.0]])
    assert np.allclose(piece_distance(pts, start, vec, norm2), [3.0, 5.0, 5.0])

"""Candidate routes on the real KMDW map: shapes, start at the agent, follow the graph, cover the branches."""

from __future__ import annotations

import numpy as np
import pytest

from descent_pyg.core.config import RouteConfig
from descent_pyg.core.geometry import point_segment_distance, to_world
from descent_pyg.maps.airfield import load_airfield
from descent_pyg.sampling.routes import OFF_GRAPH, candidate_routes, route_table

CFG = RouteConfig(num_routes=6, num_points=60)


@pytest.fixture(scope="module")
def kmdw():
    return load_airfield("KMDW")


@pytest.fixture(scope="module")
def routes(kmdw):
    return route_table(kmdw.segments, CFG)


def _junction(af, min_branches=2):
    """A taxiway segment whose successors part (>= min_branches of them, turning differently)."""
    seg = af.segments
    counts = np.bincount(seg.succ[0], minlength=len(seg.length))
    for s in np.flatnonzero((counts >= min_branches) & (seg.seg_type == 0)):
        nxt = seg.succ[1][seg.succ[0] == s]
        if np.ptp(np.abs(np.angle(np.exp(1j * (seg.heading[nxt] - seg.heading[s]))))) > 0.5:
            return int(s), nxt
    raise AssertionError("no junction found")


def test_shapes_heading_line_and_start_at_the_agent(kmdw, routes):
    s, _ = _junction(kmdw)
    pos, yaw = kmdw.segments.points[s][3], float(kmdw.segments.heading[s])
    pts, kind = candidate_routes(routes, s, pos, yaw, 6.0, 50.0)
    assert pts.shape == (CFG.num_routes + 1, CFG.num_points, 2) and kind.shape == pts.shape[:2]
    arcs = np.arange(CFG.num_points) * CFG.spacing_m
    np.testing.assert_allclose(pts[0, :, 0], arcs, atol=1e-3)  # row 0: the heading line, in the agent frame
    np.testing.assert_allclose(pts[0, :, 1], 0.0, atol=1e-3)
    assert (kind[0] == OFF_GRAPH).all()
    np.testing.assert_allclose(pts[:, 0], 0.0, atol=1e-3)  # every route starts at the agent
    again = candidate_routes(routes, s, pos, yaw, 6.0, 50.0)
    assert np.array_equal(again[0], pts) and np.array_equal(again[1], kind)  # cached paths, same answer


def test_graph_routes_lie_on_the_graph_and_take_every_branch(kmdw, routes):
    s, nxt = _junction(kmdw)
    pos, yaw = kmdw.segments.points[s][0], float(kmdw.segments.heading[s])
    pts, kind = candidate_routes(routes, s, pos, yaw, 6.0, 50.0)
    world = to_world(pts[1:], pos[None], np.array([yaw]))  # [C-1, M, 2]
    on_graph = world[kind[1:] != OFF_GRAPH]
    a, b = kmdw.segments.points[:, :-1].reshape(-1, 2), kmdw.segments.points[:, 1:].reshape(-1, 2)
    dist = np.array([point_segment_distance(p[None], a, b).min() for p in on_graph])
    assert np.percentile(dist, 99) < 3.0, "route points off the centrelines"
    for b in nxt:  # each branch's midpoint is passed by some route
        mid = kmdw.segments.points[b][len(kmdw.segments.points[b]) // 2]
        gap = np.linalg.norm(world - mid, axis=-1).min(axis=1)  # [C-1]
        assert gap.min() < 6.0, f"branch {b} not covered"


def test_far_from_the_graph_only_the_heading_line(kmdw, routes):
    s, _ = _junction(kmdw)
    pos = kmdw.segments.points[s][0] + np.array([2000.0, 2000.0])
    pts, kind = candidate_routes(routes, s, pos, 0.3, 60.0, 50.0)
    assert np.allclose(pts, pts[:1]) and (kind == OFF_GRAPH).all()


def test_faster_agents_branch_further(kmdw, routes):
    assert routes.bucket(0.0, 50.0) == 0
    assert routes.bucket(20.0, 50.0) == len(CFG.branch_lengths_m) - 1

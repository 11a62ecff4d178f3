"""Edge cases of the context sampling layer on tiny hand-made segment tables (a cross, a loop, a runway)."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, replace
from typing import List, Set

import numpy as np
import pytest

from descent_pyg.core.config import SamplerConfig
from descent_pyg.core.errors import DescentInputError
from descent_pyg.core.keys import RUNWAY, TAXIWAY
from descent_pyg.sampling.association import current_segments
from descent_pyg.sampling.khop import induced_succ_edges, prs_khop
from descent_pyg.sampling.prs import compute_prs, load_prs
from descent_pyg.sampling.samplers import build_sampler

P = 20


@dataclass
class _Table:
    points: np.ndarray
    heading: np.ndarray
    length: np.ndarray
    seg_type: np.ndarray
    runway_id: np.ndarray
    start_node: np.ndarray
    end_node: np.ndarray
    reverse: np.ndarray
    succ: np.ndarray


@dataclass
class _Field:
    icao: str
    segments: _Table


def _table(xy: List[tuple], edges: List[tuple]) -> _Table:
    """Directed segments (both directions) of straight edges ``(u, v, type, runway_id)``."""
    xy = np.asarray(xy, dtype=float)
    rows = []
    for u, v, t, r in edges:
        rows += [(u, v, t, r), (v, u, t, r)]
    start = np.array([r[0] for r in rows])
    end = np.array([r[1] for r in rows])
    frac = np.linspace(0, 1, P)[None, :, None]
    points = xy[start][:, None] + frac * (xy[end] - xy[start])[:, None]
    d = xy[end] - xy[start]
    n = len(rows)
    reverse = np.arange(n) ^ 1
    succ = [(a, b) for a in range(n) for b in range(n) if end[a] == start[b] and b != reverse[a]]
    return _Table(
        points=points, heading=np.arctan2(d[:, 1], d[:, 0]), length=np.linalg.norm(d, axis=1),
        seg_type=np.array([r[2] for r in rows]), runway_id=np.array([r[3] for r in rows]),
        start_node=start, end_node=end, reverse=reverse, succ=np.array(succ, dtype=np.int64).T,
    )


def _world() -> _Field:
    """A cross at the origin, a square loop to the south, a 3-piece runway line to the north."""
    xy = [(0, 0), (100, 0), (-100, 0), (0, 100), (0, -100),  # cross 0..4
          (-100, -100), (-200, -100), (-200, 0),  # loop 2-5-6-7-2 via node 2? (2 = (-100, 0))
          (200, -300), (200, 0), (200, 300), (200, 600)]  # runway 8..11, joined at node 9 by a taxiway
    T = TAXIWAY
    edges = [(0, 1, T, -1), (0, 2, T, -1), (0, 3, T, -1), (0, 4, T, -1),
             (2, 5, T, -1), (5, 6, T, -1), (6, 7, T, -1), (7, 2, T, -1),
             (1, 9, T, -1), (8, 9, RUNWAY, 0), (9, 10, RUNWAY, 0), (10, 11, RUNWAY, 0)]
    return _Field("TEST", _table(xy, edges))


def _reference_prs(t: _Table, s: int, cfg: SamplerConfig) -> Set[int]:
    """Plain-Python BFS definition of the PRS."""
    names = ("taxiway", "runway", "hold_line")
    succ = {a: [] for a in range(len(t.seg_type))}
    pred = {a: [] for a in range(len(t.seg_type))}
    for a, b in t.succ.T:
        succ[a].append(b)
        pred[b].append(a)

    def bfs(nbrs, depth):
        seen, q = {s: 0}, deque([s])
        while q:
            a = q.popleft()
            if seen[a] < depth:
                for b in nbrs[a]:
                    if b not in seen:
                        seen[b] = seen[a] + 1
                        q.append(b)
        return set(seen)

    fwd = bfs(succ, cfg.forward_depth[names[t.seg_type[s]]])
    out = fwd | bfs(pred, cfg.backward_depth)
    if cfg.whole_runway:
        for r in {t.runway_id[a] for a in fwd} - {-1}:
            out |= set(np.flatnonzero(t.runway_id == r).tolist())
    return out


@pytest.mark.parametrize("fd,bd,whole", [(2, 1, True), (3, 0, False), (0, 2, True), (20, 5, True)])
def test_prs_matches_python_bfs_and_khop(fd: int, bd: int, whole: bool) -> None:
    af = _world()
    t = af.segments
    cfg = SamplerConfig(forward_depth={"taxiway": fd, "runway": fd + 1, "hold_line": fd}, backward_depth=bd, whole_runway=whole)
    table = compute_prs(t.succ, t.seg_type, t.runway_id, cfg)
    khop = prs_khop(t.succ, t.seg_type, t.runway_id, np.arange(len(t.seg_type)), cfg)
    for s in range(len(t.seg_type)):
        ref = sorted(_reference_prs(t, s, cfg))
        assert table.row(s).tolist() == ref, s
        assert khop[s].tolist() == ref, s


def test_runway_line_completed_only_when_reached() -> None:
    t = _world().segments
    cfg = SamplerConfig(forward_depth={"taxiway": 1, "runway": 1, "hold_line": 1}, backward_depth=0)
    table = compute_prs(t.succ, t.seg_type, t.runway_id, cfg)
    runway = set(np.flatnonzero(t.runway_id == 0).tolist())
    to_runway = 16  # edge (1, 9) direction 1 -> 9 ends at the runway
    assert runway <= set(table.row(to_runway).tolist())
    assert not runway & set(table.row(0).tolist())  # 0 -> 1 is two hops from the runway


def test_association_heading_and_reverse_twin() -> None:
    t = _world().segments
    cfg = SamplerConfig()
    pos = np.array([[50.0, 1.0], [50.0, 1.0], [5000.0, 600.0]])
    yaw = np.array([0.0, np.pi, np.pi / 2])
    cur = current_segments(t, pos, yaw, cfg)
    assert cur[0] == 0 and cur[1] == 1  # 0->1 segment and its reverse twin
    assert cur[2] == 22  # 4.8 km away: the nearest, the runway piece 10 -> 11 heading east
    # No candidate within 10 deg of north-east: the nearest is kept (ties broken by heading).
    strict = SamplerConfig(heading_threshold_deg=10.0)
    assert current_segments(t, pos[:1], np.array([np.pi / 4]), strict)[0] == 0
    # At the junction 9, heading east (+y) picks the runway heading away from node 9.
    cur = current_segments(t, np.array([[200.0, 2.0]]), np.array([np.pi / 2]), cfg)
    assert t.seg_type[cur[0]] == RUNWAY and t.start_node[cur[0]] == 9


def test_association_fallback_to_next_candidate() -> None:
    t = _world().segments
    # 10 m off the cross's east arm, moving north: the arm 0->1 heads north (x+), the arm 0->3 east.
    cfg = SamplerConfig(heading_threshold_deg=30.0, heading_candidates=5)
    cur = current_segments(t, np.array([[10.0, 3.0]]), np.array([np.pi / 2]), cfg)
    assert (t.start_node[cur[0]], t.end_node[cur[0]]) == (0, 3)
    cfg0 = SamplerConfig(heading_threshold_deg=30.0, heading_candidates=0)
    cur0 = current_segments(t, np.array([[10.0, 3.0]]), np.array([np.pi / 2]), cfg0)
    assert t.start_node[cur0[0]] in (0, 1) and t.end_node[cur0[0]] in (0, 1)


def test_samplers_never_empty_and_sorted(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("DESCENT_CACHE", str(tmp_path))
    af = _world()
    far = np.array([[9000.0, 9000.0], [0.0, 0.0]])
    yaw = np.zeros(2)
    for name in ("prs", "radius", "topk"):
        cfg = SamplerConfig(name=name, topk=5, radius_m=50.0)
        sampler = build_sampler(af, cfg)
        for union in (False, True):
            ids = sampler.sample(far, yaw, focal=0, union_all=union)
            assert len(ids) > 0 and np.all(np.diff(ids) > 0) and ids.dtype == np.int64
    radius = build_sampler(af, SamplerConfig(name="radius", topk=5, radius_m=50.0))
    assert len(radius.sample(far, yaw, focal=0, union_all=False)) == 5  # fallback: 5 nearest
    with pytest.raises(DescentInputError):
        build_sampler(af, SamplerConfig(name="nope"))


def test_induced_edges_relabelled() -> None:
    t = _world().segments
    ids = np.array([0, 4, 8, 9, 16])
    local, eid = induced_succ_edges(t.succ, ids)
    for (la, lb), e in zip(local.T.tolist(), eid.tolist()):
        assert (ids[la], ids[lb]) == tuple(t.succ[:, e])
    inside = [(a, b) for a, b in t.succ.T if a in ids and b in ids]
    assert len(inside) == local.shape[1]


def test_prs_cache_rebuilds_when_config_changes(tmp_path) -> None:
    af = _world()
    cfg = SamplerConfig()
    first = load_prs(af, cfg, cache_dir=tmp_path)
    again = load_prs(af, cfg, cache_dir=tmp_path)
    assert not first.cached and again.cached
    assert np.array_equal(first.indices, again.indices)
    other = load_prs(af, replace(cfg, backward_depth=0), cache_dir=tmp_path)
    assert not other.cached and len(other.indices) < len(first.indices)
    assert load_prs(af, replace(cfg, topk=7), cache_dir=tmp_path).cached  # not a PRS field
    assert len(list(tmp_path.glob("*.npz"))) == 2 and not list(tmp_path.glob("*.tmp"))

"""Context sampling on the real shipped Amelia-10 maps."""

from __future__ import annotations

from collections import deque
from dataclasses import replace
from typing import Dict, List, Set

import numpy as np
import pytest

from descent_pyg.core.config import SamplerConfig
from descent_pyg.core.geometry import point_segment_distance, relative_pose, wrap_angle
from descent_pyg.data.heterograph import airfield_to_pyg
from descent_pyg.maps.airfield import load_airfield
from descent_pyg.sampling import association
from descent_pyg.sampling.association import current_segments
from descent_pyg.sampling.index import segment_index
from descent_pyg.sampling.bench import bench_airport, random_agents
from descent_pyg.sampling.khop import induced_succ_edges, prs_khop
from descent_pyg.sampling.prs import compute_prs, load_prs
from descent_pyg.sampling.samplers import PRSSampler, build_sampler
from descent_pyg.sampling.segment_arrays import segment_arrays
from descent_pyg.sampling.stats import prs_stats

AIRPORTS = ("KMSY", "KDCA", "KSFO")
EQUIVALENCE_AIRPORTS = ("KMSY", "KDCA")  # the two smallest maps: every segment checked against k_hop_subgraph
CFG = SamplerConfig()


@pytest.fixture(scope="session")
def fields() -> Dict[str, object]:
    return {icao: load_airfield(icao) for icao in AIRPORTS}


@pytest.fixture(scope="session")
def prs(fields, tmp_path_factory) -> Dict[str, object]:
    root = tmp_path_factory.mktemp("prs")
    return {icao: load_prs(af, CFG, cache_dir=root) for icao, af in fields.items()}


def _bfs_depth(nbrs: List[List[int]], start: int, limit: int) -> Dict[int, int]:
    seen, q = {start: 0}, deque([start])
    while q:
        a = q.popleft()
        if seen[a] < limit:
            for b in nbrs[a]:
                if b not in seen:
                    seen[b] = seen[a] + 1
                    q.append(b)
    return seen


@pytest.mark.parametrize("icao", AIRPORTS)
def test_association_on_segment_centre_and_reverse(fields, icao) -> None:
    seg = fields[icao].segments
    s = np.random.default_rng(1).choice(len(seg.seg_type), 300, replace=False)
    assert np.array_equal(current_segments(seg, seg.center[s], seg.heading[s], CFG), s)
    assert np.array_equal(current_segments(seg, seg.center[s], seg.heading[s] + np.pi, CFG), seg.reverse[s])


def _brute_force_choice(seg, pos: np.ndarray, yaw: float, cfg: SamplerConfig) -> int:
    a, b = seg.points[:, :-1], seg.points[:, 1:]
    d = point_segment_distance(pos[None, None, :], a, b)  # [N, P-1]
    best = d.argmin(1)
    piece = (b - a)[np.arange(len(d)), best]
    dev = np.abs(wrap_angle(np.arctan2(piece[:, 1], piece[:, 0]) - yaw))
    dist = np.round(d.min(1), 6)  # twins' reversed polylines differ by float noise: let them tie
    order = np.lexsort((dev, dist))[: 1 + cfg.heading_candidates]
    ok = dev[order] <= np.deg2rad(cfg.heading_threshold_deg)
    return int(order[ok.argmax()] if ok.any() else order[0])


@pytest.mark.parametrize("icao", ["KSFO"])
def test_association_matches_brute_force(fields, icao) -> None:
    """Random agents on and off the graph (incl. 3-8 km away, as on approach), random headings."""
    seg = fields[icao].segments
    rng = np.random.default_rng(2)
    near, _ = random_agents(seg, 80, rng, noise_m=30.0)
    far = rng.uniform(-8000, 8000, (30, 2))
    pos = np.concatenate([near, far])
    yaw = rng.uniform(-np.pi, np.pi, len(pos))
    got = current_segments(seg, pos, yaw, CFG)
    want = np.array([_brute_force_choice(seg, p, y, CFG) for p, y in zip(pos, yaw)])
    assert np.array_equal(got, want)


@pytest.mark.parametrize("icao", AIRPORTS)
def test_prs_is_exactly_the_reachable_set(fields, prs, icao) -> None:
    af = fields[icao]
    seg, table = af.segments, prs[icao]
    n = len(seg.seg_type)
    succ: List[List[int]] = [[] for _ in range(n)]
    pred: List[List[int]] = [[] for _ in range(n)]
    for a, b in seg.succ.T.tolist():
        succ[a].append(b)
        pred[b].append(a)
    runway_sets = [set(r.segments_ab) | set(r.segments_ba) for r in af.runways]
    names = ("taxiway", "runway", "hold_line")
    for s in np.random.default_rng(3).choice(n, 150, replace=False).tolist():
        row = set(table.row(s).tolist())
        assert s in row
        fwd = _bfs_depth(succ, s, CFG.forward_depth[names[seg.seg_type[s]]])
        want: Set[int] = set(fwd) | set(_bfs_depth(pred, s, CFG.backward_depth))
        for r in {int(seg.runway_id[a]) for a in fwd} - {-1}:
            assert runway_sets[r] <= row  # the whole runway line, both directions
            want |= runway_sets[r]
        assert row == want, s


def test_prs_depth_limit(fields) -> None:
    seg = fields["KSFO"].segments
    small = replace(CFG, forward_depth={"taxiway": 2, "runway": 2, "hold_line": 2}, backward_depth=0, whole_runway=False)
    table = compute_prs(seg.succ, seg.seg_type, seg.runway_id, small)
    a, b = seg.succ
    for s in range(0, len(seg.seg_type), 97):
        hop1 = set(b[a == s].tolist())
        hop2 = set(b[np.isin(a, list(hop1))].tolist())
        assert set(table.row(s).tolist()) == {s} | hop1 | hop2


@pytest.mark.parametrize("icao", EQUIVALENCE_AIRPORTS)
def test_csr_equals_k_hop_subgraph(fields, prs, icao) -> None:
    af, table = fields[icao], prs[icao]
    seg = af.segments
    edge_index = airfield_to_pyg(af)["segment", "succ", "segment"].edge_index
    sets = prs_khop(edge_index, seg.seg_type, seg.runway_id, np.arange(len(seg.seg_type)), CFG)
    assert len(sets) == len(seg.seg_type) > 0
    for s, ref in enumerate(sets):
        assert np.array_equal(table.row(s), ref), s


def test_induced_succ_edges(fields, prs) -> None:
    af = fields["KSFO"]
    ids = prs["KSFO"].row(123).astype(np.int64)
    local, eid = induced_succ_edges(af, ids)
    succ = af.segments.succ
    inside = np.isin(succ[0], ids) & np.isin(succ[1], ids)
    assert np.array_equal(np.sort(eid.numpy()), np.flatnonzero(inside))
    assert np.array_equal(ids[local.numpy()], succ[:, eid.numpy()])


@pytest.mark.parametrize("icao", AIRPORTS)
def test_polyline_distance_bitwise_equals_geometry(fields, icao) -> None:
    """The precomputed-piece distance is point_segment_distance over the polyline, bit for bit."""
    index = segment_index(fields[icao].segments)
    rng = np.random.default_rng(3)
    rows = rng.integers(0, len(index.phys), 4000)
    pos = index.points[index.phys[rows], rng.integers(0, index.points.shape[1], 4000)] + rng.normal(0, 20, (4000, 2))
    pos[:500] = index.points[index.phys[rows[:500]], 0]  # exactly on a polyline vertex
    dist, yaw = association._polyline_distance(index, rows, pos)
    poly = index.points[index.phys[rows]]  # [Q, P, 2]
    a, b = poly[:, :-1], poly[:, 1:]
    ref = point_segment_distance(pos[:, None, :], a, b)  # [Q, P-1]
    best = np.argmin(ref, axis=-1)
    q = np.arange(len(rows))
    piece = b[q, best] - a[q, best]
    assert np.array_equal(dist, ref[q, best])
    assert np.array_equal(yaw, np.arctan2(piece[:, 1], piece[:, 0]))


def test_grouped_association_equals_one_call_per_group(fields) -> None:
    """One call over many scenes (groups) returns exactly what one call per scene returns."""
    seg = fields["KSFO"].segments
    rng = np.random.default_rng(4)
    longest = np.argsort(-seg.length)[:60]  # alone on a long segment: few candidates, fewer exact ranks
    lone = seg.center[longest] + rng.normal(0, 3, (60, 2))
    near = seg.center[rng.integers(0, len(seg.length), 120)] + rng.normal(0, 15, (120, 2))
    pos = np.concatenate([lone[:30], np.stack([lone[30:], near[:30]], 1).reshape(-1, 2), near[30:]])
    yaw = rng.uniform(-np.pi, np.pi, len(pos))
    sizes = np.r_[np.ones(30, int), np.full(30, 2), rng.multinomial(90, np.ones(20) / 20)]
    sizes = sizes[sizes > 0]
    groups = np.repeat(np.arange(len(sizes)) * 3 + 1, sizes)
    index = segment_index(seg)
    _, _, _, m, _ = association._ranked_candidates(index, pos, yaw, np.repeat(np.arange(len(sizes)), sizes), 48, 6)
    assert (m < 6).any() and (m == 6).any()  # both regimes of the exact-rank count occur
    bounds = np.r_[0, np.cumsum(sizes)]
    for cfg in (CFG, replace(CFG, heading_candidates=1, heading_threshold_deg=20.0)):
        each = [current_segments(seg, pos[a:b], yaw[a:b], cfg) for a, b in zip(bounds[:-1], bounds[1:])]
        assert np.array_equal(current_segments(seg, pos, yaw, cfg, groups=groups), np.concatenate(each))


@pytest.mark.parametrize("icao", ["KSFO", "KDCA"])
def test_segment_arrays_induced_succ(fields, prs, icao) -> None:
    """Induced succ edges and their attributes equal k-hop's subgraph and a per-set relative_pose."""
    seg = fields[icao].segments
    arrays = segment_arrays(seg)
    assert arrays is segment_arrays(seg)  # cached per table
    for s in np.random.default_rng(0).choice(len(seg.length), 40, replace=False):
        ids = prs[icao].row(int(s)).astype(np.int64)
        ei, ea = arrays.induced_succ(arrays.local_ids(ids))
        local, _ = induced_succ_edges(seg.succ, ids)
        assert ei.dtype == np.int64 and np.array_equal(ei, local.numpy())
        pos, yaw = seg.center[ids], seg.heading[ids]
        ref = relative_pose(pos[ei[0]], yaw[ei[0]], pos[ei[1]], yaw[ei[1]])
        assert ea.dtype == np.float32 and np.array_equal(ea, ref)


@pytest.mark.parametrize("icao", ["KSFO"])
def test_samplers_on_real_map(fields, prs, icao) -> None:
    af = fields[icao]
    seg = af.segments
    pos, yaw = random_agents(seg, 6, np.random.default_rng(4), noise_m=40.0)
    pts = seg.points  # [N, P, 2]
    samplers = {"prs": PRSSampler(af, CFG, prs=prs[icao])}
    samplers.update({name: build_sampler(af, replace(CFG, name=name)) for name in ("radius", "topk")})
    for focal in range(len(pos)):
        dmin = np.linalg.norm(pts - pos[focal], axis=-1).min(1)  # [N] nearest point distance
        out = {name: s.sample(pos, yaw, focal, union_all=False) for name, s in samplers.items()}
        for ids in out.values():
            assert len(ids) and ids.dtype == np.int64 and np.all(np.diff(ids) > 0)
        assert np.array_equal(out["radius"], np.flatnonzero(dmin <= CFG.radius_m))
        assert len(out["topk"]) == CFG.topk
        outside = np.setdiff1d(np.arange(len(dmin)), out["topk"])
        assert dmin[out["topk"]].max() <= dmin[outside].min() + 1e-9
        cur = current_segments(seg, pos[focal : focal + 1], yaw[focal : focal + 1], CFG)[0]
        assert np.array_equal(out["prs"], prs[icao].row(cur))
    union = samplers["prs"].sample(pos, yaw, 0, union_all=True)
    cur = current_segments(seg, pos, yaw, CFG)
    assert np.array_equal(union, np.unique(np.concatenate([prs[icao].row(c) for c in cur])))


def test_prs_cache_invalidation(fields, tmp_path) -> None:
    af = fields["KDCA"]
    first = load_prs(af, CFG, cache_dir=tmp_path)
    assert not first.cached and load_prs(af, CFG, cache_dir=tmp_path).cached
    deeper = load_prs(af, replace(CFG, forward_depth={"taxiway": 25, "runway": 20, "hold_line": 20}), cache_dir=tmp_path)
    assert not deeper.cached and len(deeper.indices) > len(first.indices)
    assert not load_prs(af, replace(CFG, whole_runway=False), cache_dir=tmp_path).cached
    assert load_prs(af, CFG, cache_dir=tmp_path).cached
    assert len(list(tmp_path.glob("*.npz"))) == 3


def test_stats_and_bench(fields, prs, tmp_path) -> None:
    af = fields["KDCA"]
    st = prs_stats(af, CFG, cache_dir=tmp_path)
    sizes = prs["KDCA"].sizes()
    assert st["max"] == sizes.max() and st["median"] == np.median(sizes)
    assert 0 < st["fraction_of_map"] < 1 and st["reach_m_median"] > 0
    res = bench_airport(af, CFG, agents=200, repeats=1, seed=0)
    assert res["num_segments"] == len(af.segments.seg_type) and res["lookup_us_median"] > 0

"""AmeliaSceneDataset on a real simulated root: schema, batching offsets, current segment, PRS context."""

from dataclasses import replace

import numpy as np
import pytest
import torch
from torch_geometric.loader import DataLoader

from descent_pyg.core import keys as K
from descent_pyg.core.config import Config, SceneConfig
from descent_pyg.core.geometry import relative_pose, to_local, wrap_angle
from descent_pyg.data.dataset import AirportScenes, AmeliaSceneDataset, build_item
from descent_pyg.data.scene_arrays import agent_tensors, segment_agent_edges
from descent_pyg.data.scene_items import pushed_back
from descent_pyg.sampling.association import current_segments
from descent_pyg.sampling.routes import candidate_routes, route_table
from descent_pyg.sampling.samplers import build_sampler

H, F = K.HIST_LEN, K.FUT_LEN


@pytest.fixture(scope="session")
def prs_ds(sim_root_4days):
    cfg = Config.from_dict({"data": {"data_root": str(sim_root_4days), "airports": ["KMDW"], "scene_stride": 40}})
    return AmeliaSceneDataset(cfg, "train")


def _sample_ids(ds, n=12):
    return np.linspace(0, len(ds) - 1, n).astype(int).tolist()


def test_items_follow_schema(prs_ds):
    part = prs_ds.parts[0]
    for i in _sample_ids(prs_ds):
        d = prs_ds[i]
        a, s = d[K.AGENT], d[K.SEGMENT]
        n, m = int(a.num_nodes), int(s.num_nodes)
        assert a.hist.shape[:2] == (n, H) and a.hist.dtype == torch.float32
        assert a.hist_mask.shape == (n, H) and a.hist_mask.dtype == torch.bool
        assert a.pos.shape == (n, 2) and a.yaw.shape == (n,) and a.z.shape == (n,)
        assert a.cls.dtype == torch.long and set(a.cls.tolist()) <= {K.AIRCRAFT, K.GROUND_VEHICLE}
        assert a.fut.shape == (n, F, 3) and a.fut_mask.shape == (n, F) and a.fut_mask.dtype == torch.bool
        assert int(a.focal.sum()) == 1 and a.cur_seg.dtype == torch.long
        assert s.points.shape[0] == m and s.points.shape[2] == 2 and s.points.dtype == torch.float32
        assert s.global_id.dtype == torch.long and bool((s.global_id[1:] > s.global_id[:-1]).all())
        for et in K.EDGE_TYPES:
            ei, ea = d[et].edge_index, d[et].edge_attr
            assert ei.dtype == torch.long and ei.shape[0] == 2 and ea.shape == (ei.shape[1], 4)
        # fut_mask only at [ORG] steps of the CSV, for the scene's own agents
        _, j = prs_ds.locate(i)
        scene = part.index.scene(int(part.scenes[j]))
        org = torch.from_numpy(scene.mask[:, H:])
        assert not bool((a.fut_mask & ~org).any())
        assert bool(a.fut_mask.any())
        assert d.agent_id == int(scene.agent_ids[int(part.focal[j])])
        assert bool(a.focal[int(part.focal[j])])


def test_batching_keeps_offsets_and_masks(prs_ds):
    items = [prs_ds[i] for i in _sample_ids(prs_ds, 8)]
    assert len({int(d[K.AGENT].num_nodes) for d in items}) > 1 and len({int(d[K.SEGMENT].num_nodes) for d in items}) > 1
    batch = next(iter(DataLoader(items, batch_size=len(items), shuffle=False)))
    ptr = {nt: batch[nt].ptr for nt in (K.AGENT, K.SEGMENT)}
    for et in K.EDGE_TYPES:
        ei = batch[et].edge_index
        src_g, dst_g = batch[et[0]].batch[ei[0]], batch[et[2]].batch[ei[1]]
        assert torch.equal(src_g, dst_g)  # every edge stays inside its own scene
        offset = torch.cat([ptr[et[0]][g].repeat(d[et].edge_index.shape[1]) for g, d in enumerate(items)])
        doff = torch.cat([ptr[et[2]][g].repeat(d[et].edge_index.shape[1]) for g, d in enumerate(items)])
        own = torch.cat([d[et].edge_index for d in items], dim=1)
        assert torch.equal(ei, own + torch.stack([offset, doff]))
    for key in ("focal", "hist_mask", "fut_mask"):
        assert torch.equal(batch[K.AGENT][key], torch.cat([d[K.AGENT][key] for d in items]))
    assert torch.equal(torch.bincount(batch[K.AGENT].batch[batch[K.AGENT].focal]), torch.ones(len(items), dtype=torch.long))
    assert torch.as_tensor(batch.agent_id).tolist() == [d.agent_id for d in items]  # ints collate to a tensor
    assert list(batch.file) == [d.file for d in items]


def test_focal_current_segment_and_prs_row(prs_ds):
    part = prs_ds.parts[0]
    for i in _sample_ids(prs_ds):
        d = prs_ds[i]
        a = d[K.AGENT]
        f = int(a.focal.nonzero()[0, 0])
        cur = int(a.cur_seg[f])
        assert 0 <= cur < int(d[K.SEGMENT].num_nodes)
        g = int(d[K.SEGMENT].global_id[cur])
        expect = current_segments(part.airfield.segments, a.pos[f:f + 1].double().numpy(),
                                  a.yaw[f:f + 1].double().numpy(), prs_ds.cfg.sampler)[0]
        assert g == expect
        row = part.sampler.prs.row(g)
        assert np.array_equal(d[K.SEGMENT].global_id.numpy(), row.astype(np.int64))  # focal-only PRS context


def test_sampler_reuses_given_current_segments(prs_ds):
    part = prs_ds.parts[0]
    rng = np.random.default_rng(0)
    pos = part.airfield.segments.center[rng.choice(len(part.airfield.segments), 6)] + rng.normal(0, 5, (6, 2))
    yaw = rng.uniform(-np.pi, np.pi, 6)
    cur = current_segments(part.airfield.segments, pos, yaw, prs_ds.cfg.sampler)
    for union in (False, True):
        assert np.array_equal(part.sampler.sample(pos, yaw, 2, union), part.sampler.sample(pos, yaw, 2, union, cur=cur))


def _segment_agent_edges_reference(seg_pos, agent_pos, focal, k):
    """The original per-agent loop (kept here to pin the vectorised version's output)."""
    s, a = len(seg_pos), len(agent_pos)
    d = np.linalg.norm(seg_pos[:, None, :] - agent_pos[None, :, :], axis=-1)
    kk = min(k, s)
    nearest = np.argpartition(d, kk - 1, axis=0)[:kk] if kk < s else np.tile(np.arange(s)[:, None], (1, a))
    src = [nearest[:, j] for j in range(a) if j != focal] + [np.arange(s)]
    dst = [np.full(len(nearest), j) for j in range(a) if j != focal] + [np.full(s, focal)]
    return np.stack([np.concatenate(src), np.concatenate(dst)]).astype(np.int64)


@pytest.mark.parametrize("s,a,focal,k", [(40, 5, 2, 16), (10, 4, 0, 16), (30, 1, 0, 8), (16, 3, 2, 16)])
def test_segment_agent_edges_match_reference(s, a, focal, k):
    rng = np.random.default_rng(s * 7 + a)
    seg, ag = rng.normal(0, 100, (s, 2)), rng.normal(0, 100, (a, 2))
    assert np.array_equal(segment_agent_edges(seg, ag, focal, k), _segment_agent_edges_reference(seg, ag, focal, k))


def _reference_agents(seq, mask, types, cfg):
    """The agent attributes computed step by step as before the speed-up (pins agent_tensors)."""
    h = cfg.hist_len
    xy = seq[:, :, [K.SEQ_X, K.SEQ_Y]] * 1000.0
    z, yaw_all = seq[:, :, K.SEQ_Z], np.radians(seq[:, :, K.SEQ_HEADING])
    exists = np.isfinite(xy).all(-1) & np.isfinite(z) & np.isfinite(yaw_all)
    pos, yaw, z_now = xy[:, h - 1], yaw_all[:, h - 1], z[:, h - 1]
    hist_xy = to_local(xy[:, :h], pos, yaw)
    dyaw = wrap_angle(yaw_all[:, :h] - yaw[:, None])
    feats = [hist_xy[..., 0], hist_xy[..., 1], z[:, :h] - z_now[:, None], seq[:, :h, K.SEQ_SPEED] * K.KNOTS_TO_MPS,
             np.cos(dyaw), np.sin(dyaw)] + ([(~mask[:, :h]).astype(np.float64)] if cfg.encode_interp else [])
    hist = np.nan_to_num(np.stack(feats, -1), nan=0.0, posinf=0.0, neginf=0.0)
    hist[~exists[:, :h]] = 0.0
    fut = np.nan_to_num(np.concatenate([to_local(xy[:, h:], pos, yaw), (z[:, h:] - z_now[:, None])[..., None]], -1))
    cls = [K.AMELIA_TYPE_TO_CLASS.get(int(t), K.GROUND_VEHICLE) for t in types]
    return {"hist": hist.astype(np.float32), "hist_mask": exists[:, :h], "pos": pos.astype(np.float32),
            "yaw": yaw.astype(np.float32), "z": np.nan_to_num(z_now).astype(np.float32), "cls": np.array(cls, np.int64),
            "fut": fut.astype(np.float32), "fut_mask": mask[:, h:] & exists[:, h:]}


def _reference_item(part, sid, focal, cfg):
    """Stores, keys, values and edge order of an item, from per-scene gathers and per-relation loops."""
    scene, seg = part.index.scene(sid), part.airfield.segments
    agents = _reference_agents(scene.seq, scene.mask, scene.agent_types, cfg.scenes)
    pos, yaw = agents["pos"].astype(np.float64), agents["yaw"].astype(np.float64)
    cur = current_segments(seg, pos, yaw, cfg.sampler)
    ids = part.sampler.sample(pos, yaw, focal, cur=cur)
    local = np.full(len(seg.length), -1)
    local[ids] = np.arange(len(ids))
    focal_mask = np.arange(len(pos)) == focal
    agent = {**agents, "focal": focal_mask, "cur_seg": local[cur], "num_nodes": len(pos)}
    segment = {"points": seg.local_points[ids].astype(np.float32), "pos": seg.center[ids].astype(np.float32),
               "yaw": seg.heading[ids].astype(np.float32), "seg_type": seg.seg_type[ids].astype(np.int64),
               "length": seg.length[ids].astype(np.float32), "global_id": ids.astype(np.int64), "num_nodes": len(ids)}
    inside = (local[seg.succ[0]] >= 0) & (local[seg.succ[1]] >= 0)
    sp, sy = seg.center[ids], seg.heading[ids]
    s2a = _segment_agent_edges_reference(sp, pos, focal, cfg.scenes.segment_neighbors)
    d = np.linalg.norm(pos[:, None] - pos[None, :], axis=-1)
    a2a = np.stack(np.nonzero((d < cfg.scenes.agent_radius_m) & ~np.eye(len(pos), dtype=bool)))
    edges = {K.SUCC: (local[seg.succ[:, inside]], sp, sy, sp, sy), K.SEG_TO_AGENT: (s2a, sp, sy, pos, yaw),
             K.AGENT_TO_AGENT: (a2a, pos, yaw, pos, yaw)}
    speed = float(agents["hist"][focal, -1, 3]) if agents["hist_mask"][focal, -1] else 0.0
    behind = None  # a pushback's paths behind the agent (pushed_back is tested on its own)
    if cfg.routes.reverse_routes > 0 and speed < cfg.routes.reverse_speed_mps and pushed_back(agents["hist"][focal],
                                                                                             agents["hist_mask"][focal]):
        behind = int(current_segments(seg, pos[focal][None], np.array([float(yaw[focal]) + np.pi]), cfg.sampler)[0])
    pts, kind = candidate_routes(route_table(seg, cfg.routes), int(cur[focal]), pos[focal], float(yaw[focal]), speed,
                                 float(cfg.scenes.fut_len), behind)
    out = {K.AGENT: agent, K.SEGMENT: segment, K.ROUTE: {"pts": pts, "kind": kind, "num_nodes": len(pts)}}
    for et, (ei, p0, y0, p1, y1) in edges.items():
        out[et] = {"edge_index": ei, "edge_attr": relative_pose(p0[ei[0]], y0[ei[0]], p1[ei[1]], y1[ei[1]])}
    return out


@pytest.mark.parametrize("overrides", [{}, {"sampler": {"union_all_agents": True}, "scenes": {"encode_interp": True}},
                                       {"sampler": {"forward_depth": {"taxiway": 10, "runway": 10, "hold_line": 10},
                                                    "backward_depth": 2}, "scenes": {"segment_neighbors": 8}}])
def test_items_equal_reference_build(prs_ds, overrides):
    """Built items equal a plain per-scene construction: same stores, keys (in order), dtypes and values."""
    cfg = Config.from_dict({"data": {"data_root": str(prs_ds.data_root), "airports": ["KMDW"]}, **overrides})
    part = prs_ds.parts[0]
    if overrides:
        part = AirportScenes(part.icao, part.airfield, build_sampler(part.airfield, cfg.sampler), part.index,
                          part.scenes, part.focal)
    for j in np.linspace(0, len(part.scenes) - 1, 10).astype(int):
        sid, focal = int(part.scenes[j]), int(part.focal[j])
        got, ref = build_item(part, sid, focal, cfg), _reference_item(part, sid, focal, cfg)
        assert [s._key for s in got.node_stores] == [K.AGENT, K.SEGMENT, K.ROUTE]
        assert [s._key for s in got.edge_stores] == [K.SUCC, K.SEG_TO_AGENT, K.AGENT_TO_AGENT]
        for key, want in ref.items():
            store = got[key]
            assert list(store.keys()) == list(want.keys()), key
            for name, value in want.items():
                have = store[name]
                if name == "num_nodes":
                    assert have == value
                    continue
                exp = torch.from_numpy(np.ascontiguousarray(value))
                assert have.dtype == exp.dtype and torch.equal(have, exp), (key, name)
        assert (got.airport, got.agent_id) == ("KMDW", int(part.index.scene(sid).agent_ids[focal]))


@pytest.mark.parametrize("interp", [False, True])
def test_agent_tensors_match_reference_with_non_finite_values(interp):
    """NaN / inf inputs are zeroed (history), NaN-only zeroed (future, z) exactly as the reference does."""
    rng = np.random.default_rng(5)
    seq = rng.normal(0.0, 1.0, (6, H + F, 9))
    seq[..., K.SEQ_HEADING] = rng.uniform(0, 360, (6, H + F))
    seq[0, 3, K.SEQ_X] = np.nan
    seq[1, 2, K.SEQ_SPEED] = np.inf
    seq[2, H + 4, K.SEQ_Y] = np.nan
    seq[3, H - 1, K.SEQ_Z] = np.nan
    seq[4, 5, K.SEQ_HEADING] = -np.inf
    mask = rng.random((6, H + F)) > 0.2
    types = np.array([0, 1, 2, 3, -1, 0])
    cfg = replace(SceneConfig(), encode_interp=interp)
    got, ref = agent_tensors(seq, mask, types, cfg), _reference_agents(seq, mask, types, cfg)
    assert list(got) == list(ref)
    for key in ref:
        assert got[key].dtype == ref[key].dtype and np.array_equal(got[key], ref[key], equal_nan=False), key


def _assert_same_item(a, b):
    assert [getattr(s, "_key", None) for s in a.stores] == [getattr(s, "_key", None) for s in b.stores]
    for sa, sb in zip(a.stores, b.stores):
        assert list(sa.keys()) == list(sb.keys())
        for key in sa.keys():
            x, y = sa[key], sb[key]
            if isinstance(x, torch.Tensor):
                assert x.dtype == y.dtype and torch.equal(x, y), key
            else:
                assert x == y, key


def test_getitems_equals_getitem_and_loader_batches(prs_ds):
    """The bulk path DataLoader uses (one call per batch) builds exactly the items of ``ds[i]``."""
    ids = [int(i) for i in np.random.default_rng(1).permutation(len(prs_ds))[:24]] + [0, 0]
    for i, item in zip(ids, prs_ds.__getitems__(ids)):
        _assert_same_item(item, prs_ds[i])
    sub = prs_ds[::3]  # an index_select view: positions go through its indices()
    _assert_same_item(sub.__getitems__([2])[0], prs_ds[6])
    batch = next(iter(DataLoader(prs_ds, batch_size=8, shuffle=False)))
    ref = next(iter(DataLoader([prs_ds[i] for i in range(8)], batch_size=8, shuffle=False)))
    _assert_same_item(batch, ref)
    def tag(d):
        d.tag = 1
        return d

    prs_ds.transform = tag
    try:
        assert [d.tag for d in prs_ds.__getitems__([3, 5])] == [1, 1]
    finally:
        prs_ds.transform = None


def test_test_focal_agents_do_not_move_with_the_training_seed(prs_ds):
    """Random focal agents of val/test depend on data.eval_seed only, those of train on train.seed."""
    def focals(split, **data):
        cfg = Config.from_dict({"data": {"data_root": str(prs_ds.data_root), "airports": ["KMDW"], "scene_stride": 40,
                                         "focal": "random", **data.get("data", {})}, "train": data.get("train", {})})
        return AmeliaSceneDataset(cfg, split).parts[0].focal

    for split in ("val", "test"):
        assert np.array_equal(focals(split, train={"seed": 1}), focals(split, train={"seed": 2}))
    assert not np.array_equal(focals("test", data={"eval_seed": 1}), focals("test", data={"eval_seed": 2}))
    assert not np.array_equal(focals("train", train={"seed": 1}), focals("train", train={"seed": 2}))


def test_focal_redraw_draws_other_agents_each_epoch(prs_ds):
    """data.focal_redraw: the training split's focal agents change with the epoch (seeded, reproducible), epoch 0
    keeps the draws of a dataset without it, validation never changes, and the scene cache drops stale graphs."""
    from descent_pyg.data.scene_cache import CachedScenes

    def dataset(split, redraw):
        cfg = Config.from_dict({"data": {"data_root": str(prs_ds.data_root), "airports": ["KMDW"], "scene_stride": 20,
                                         "focal": "random", "focal_redraw": redraw}})
        return AmeliaSceneDataset(cfg, split)

    plain, ds = dataset("train", False), dataset("train", True)
    first = ds.parts[0].focal.copy()
    assert np.array_equal(first, plain.parts[0].focal)
    assert not plain.set_epoch(1) and np.array_equal(plain.parts[0].focal, first)
    cache = CachedScenes(ds, 1000)
    before = cache[0]
    assert cache.set_epoch(1) and cache.cached == 0
    second = ds.parts[0].focal.copy()
    assert (second != first).mean() > 0.3  # most scenes hold several valid agents
    assert not ds.set_epoch(1)  # the same epoch again: nothing changes
    assert np.array_equal(dataset("train", True).parts[0].focal, first)  # a fresh dataset starts from epoch 0
    again = dataset("train", True)
    again.set_epoch(1)
    assert np.array_equal(again.parts[0].focal, second)
    j = int(np.flatnonzero(second != first)[0])
    _assert_same_item(cache[j], build_item(ds.parts[0], int(ds.parts[0].scenes[j]), int(second[j]), ds.cfg))
    assert cache.set_epoch(0) and np.array_equal(ds.parts[0].focal, first)
    _assert_same_item(cache[0], before)
    val = dataset("val", True)
    kept = val.parts[0].focal.copy()
    assert not val.set_epoch(3) and np.array_equal(val.parts[0].focal, kept)


def test_pushed_back_needs_backward_motion_at_a_reported_speed():
    """A pushback: the agent's first position lies > 3 m ahead along its nose and its speed reached 0.5 m/s. Position
    noise of a lined-up aircraft (reported speed 0) or forward taxiing is none; nor is a history of one valid step."""
    h = np.zeros((10, 6), np.float32)
    h[:, 0] = np.linspace(9.0, 0.0, 10)  # moved 9 m against its nose
    h[:, 3] = 1.2  # pushback speed
    mask = np.ones(10, bool)
    assert pushed_back(h, mask)
    assert not pushed_back(np.where(np.arange(6) == 3, 0.0, h), mask)  # drift, reported speed 0
    assert not pushed_back(h * np.array([-1, 1, 1, 1, 1, 1], np.float32), mask)  # moving forward
    only_last = np.zeros(10, bool)
    only_last[-1] = True
    assert not pushed_back(h, only_last)
    late = mask.copy()
    late[:7] = False  # the valid part moved 2 m only
    assert not pushed_back(h, late)

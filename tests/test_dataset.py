"""AmeliaSceneDataset on a real simulated root: schema, batching offsets, current segment, PRS context."""

import numpy as np
import pytest
import torch
from torch_geometric.loader import DataLoader

from descent_pyg.core import keys as K
from descent_pyg.core.config import Config
from descent_pyg.data.dataset import AmeliaSceneDataset
from descent_pyg.data.heterograph import segment_agent_edges
from descent_pyg.sampling.association import current_segments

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

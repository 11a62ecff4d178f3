"""Mirror augmentation (data/mirror.py) on real KMDW scenes and real batches: an involution, an exact
reflection of every stored quantity, the route flow and the map term read on the real airfield, a training run."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
import torch
from torch_geometric.loader import DataLoader

from descent_pyg.core.config import Config
from descent_pyg.core.errors import DescentInputError
from descent_pyg.core.keys import AGENT, AGENT_TO_AGENT, MIRRORED, ROUTE, SEG_TO_AGENT, SEGMENT
from descent_pyg.data.dataset import AmeliaSceneDataset
from descent_pyg.core.geometry import real_frame, relative_pose_t, to_world_t
from descent_pyg.data.mirror import mirror_scenes
from descent_pyg.training.run import build_model, raster_set
from descent_pyg.training.step import RealFrameLookup
from conftest import tiny_config_dict


def _config(root) -> Config:
    """The default decoder (route goals, route flow), small widths; critical agents, so turns are present."""
    return Config.from_dict({
        "data": {"data_root": str(root), "airports": ["KMDW"], "scene_stride": 30, "focal": "critical"},
        "sampler": {"forward_depth": {"taxiway": 4, "runway": 4, "hold_line": 4}, "backward_depth": 1},
        "routes": {"num_routes": 6, "num_points": 60},
        "model": {"hidden_dim": 32, "num_heads": 2, "motion_layers": 1, "scene_layers": 1, "decoder_depth": 1,
                  "dropout": 0.0},
    })


@pytest.fixture(scope="module")
def ds(sim_root_4days):
    return AmeliaSceneDataset(_config(sim_root_4days), "val")


def _batch(ds, n=6):
    return next(iter(DataLoader([ds[i] for i in range(n)], batch_size=n)))


def test_mirroring_twice_gives_back_the_batch_exactly(ds):
    batch = _batch(ds)
    which = torch.tensor([True, False, True, True, False, True])
    original = batch.clone()
    once = mirror_scenes(batch.clone(), which)
    agent = once[AGENT]
    moved = which[agent.batch]
    assert torch.equal(agent.hist[moved][..., 1], -original[AGENT].hist[moved][..., 1])
    assert torch.equal(agent.hist[~moved], original[AGENT].hist[~moved])  # the others untouched
    assert torch.equal(once[MIRRORED], which)
    twice = mirror_scenes(once, which)
    for store, key in [(AGENT, "hist"), (AGENT, "fut"), (AGENT, "pos"), (AGENT, "yaw"), (SEGMENT, "points"),
                       (SEGMENT, "pos"), (SEGMENT, "yaw"), (ROUTE, "pts"), (SEG_TO_AGENT, "edge_attr")]:
        assert torch.equal(twice[store][key], original[store][key]), (store, key)
    assert not bool(twice[MIRRORED].any())
    assert torch.equal(real_frame(torch.ones(6, 3, 2), twice), torch.ones(6, 3, 2))


def _reflect(world: torch.Tensor) -> torch.Tensor:
    return world * torch.tensor([1.0, -1.0])


def test_a_mirrored_scene_is_the_scene_of_the_reflected_airfield(ds):
    """Every stored quantity is a function of world geometry: mapped back to the world through the mirrored poses,
    the histories, futures, segment points and routes are the reflection of the originals, and the stored relative
    poses are those recomputed from the mirrored poses (what a scene built on the reflected airfield holds)."""
    batch = _batch(ds)
    m = mirror_scenes(batch.clone(), torch.ones(6, dtype=torch.bool))
    a, am = batch[AGENT], m[AGENT]
    for key in ("hist", "fut"):
        local, local_m = a[key][..., :2], am[key][..., :2]
        world = to_world_t(local, a.pos, a.yaw)
        assert torch.allclose(to_world_t(local_m, am.pos, am.yaw), _reflect(world), atol=1e-3), key
    s, sm = batch[SEGMENT], m[SEGMENT]
    assert torch.allclose(to_world_t(sm.points, sm.pos, sm.yaw), _reflect(to_world_t(s.points, s.pos, s.yaw)), atol=1e-3)
    focal = a.focal.nonzero().view(-1)
    pts, pts_m = batch[ROUTE].pts.view(6, -1, 2), m[ROUTE].pts.view(6, -1, 2)
    assert torch.allclose(to_world_t(pts_m, am.pos[focal], am.yaw[focal]),
                          _reflect(to_world_t(pts, a.pos[focal], a.yaw[focal])), atol=1e-3)
    for etype, src in ((SEG_TO_AGENT, sm), (AGENT_TO_AGENT, am)):
        ei = m[etype].edge_index
        recomputed = relative_pose_t(src.pos[ei[0]], src.yaw[ei[0]], am.pos[ei[1]], am.yaw[ei[1]])
        stored = m[etype].edge_attr
        assert torch.allclose(stored[:, :3], recomputed[:, :3], atol=1e-3), etype
        assert torch.allclose(torch.sin(stored[:, 3]), torch.sin(recomputed[:, 3]), atol=1e-4), etype
    assert float(a.hist[a.focal][..., 1].abs().max()) > 1.0  # lateral history present to reflect


def test_the_route_flow_reads_a_mirrored_scene_on_the_real_airfield(ds):
    """The one absolute-frame input of the default model: its routes' flow tokens are the original's."""
    torch.manual_seed(0)
    net = build_model(ds.cfg).eval()
    assert net.decoder.flow is not None
    batch = _batch(ds)
    which = torch.tensor([True, True, False, True, False, True])
    m = mirror_scenes(batch.clone(), which)
    with torch.no_grad():
        plain = net.decoder.flow(batch[ROUTE].pts.view(6, -1, 60, 2), batch)
        flipped = net.decoder.flow(m[ROUTE].pts.view(6, -1, 60, 2), m)
        naive = net.decoder.flow(m[ROUTE].pts.view(6, -1, 60, 2), _unflagged(m))
    assert torch.allclose(flipped, plain, atol=1e-4)
    assert not torch.allclose(naive[which], plain[which], atol=1e-2)  # without reading it back it would differ


def _unflagged(data):
    out = data.clone()
    del out[MIRRORED]
    return out


def test_the_map_term_of_a_mirrored_scene_is_looked_up_on_the_real_airfield(ds):
    """Reflected points looked up through the real-frame lookup cost what the originals cost; looked up naively on
    the (asymmetric) raster they would not."""
    from descent_pyg.losses.sdf import sdf_penalty

    rasters = raster_set(ds.airfields(), ds.airports)
    batch = _batch(ds)
    m = mirror_scenes(batch.clone(), torch.ones(6, dtype=torch.bool))
    focal = batch[AGENT].focal.nonzero().view(-1)
    routes = batch[ROUTE].pts.view(6, -1, 60, 2)  # [B, C, M, 2] as "modes"
    routes_m = m[ROUTE].pts.view(6, -1, 60, 2)
    idx = torch.zeros(6, dtype=torch.long)
    args = (rasters, idx, 10.0)
    plain, _ = sdf_penalty(routes, batch[AGENT].pos[focal], batch[AGENT].yaw[focal], *args)
    real = RealFrameLookup(rasters, m)
    flipped, _ = sdf_penalty(routes_m, m[AGENT].pos[focal], m[AGENT].yaw[focal], real, idx, 10.0)
    naive, _ = sdf_penalty(routes_m, m[AGENT].pos[focal], m[AGENT].yaw[focal], *args)
    assert float(plain.max()) > 0.0  # the heading lines leave the map somewhere
    assert torch.allclose(flipped, plain, atol=1e-3)
    assert not torch.allclose(naive, plain, atol=1.0)


def test_mirror_prob_out_of_range_is_named():
    with pytest.raises(DescentInputError, match="train.mirror_prob"):
        Config.from_dict({"train": {"mirror_prob": 1.5}})


def test_training_with_mirrored_scenes_runs_from_the_cli(sim_root_4days, tmp_path):
    cfg = tiny_config_dict(sim_root_4days, tmp_path / "run")
    cfg["train"]["max_epochs"] = 1
    cfg["train"]["mirror_prob"] = 0.5
    path = tmp_path / "mirror.json"
    path.write_text(json.dumps(cfg))
    proc = subprocess.run([sys.executable, "-m", "descent_pyg.cli.main", "train", "--config", str(path)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    log = [json.loads(line) for line in (tmp_path / "run" / "log.jsonl").read_text().splitlines()]
    assert log and all(torch.isfinite(torch.tensor(r["train_loss"])) for r in log if "train_loss" in r)

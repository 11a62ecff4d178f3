"""Route-flow embedding (model/route_flow.py): a route's token depends on its course on the airfield, and a
route decoder with it can tell apart two scenes that look the same from the aircraft but lie at different
places of the airport; the relative-only decoder cannot. Real KMDW map data and real batches."""

from __future__ import annotations

import math

import pytest
import torch
from torch_geometric.data import Batch
from torch_geometric.loader import DataLoader

from descent_pyg.core.config import Config
from descent_pyg.core.errors import DescentInputError
from descent_pyg.core.geometry_t import to_local_t, to_world_t
from descent_pyg.core.keys import AGENT, ROUTE, SEGMENT
from descent_pyg.data.dataset import AmeliaSceneDataset
from descent_pyg.model.route_decoder import along_route, routes_dense
from descent_pyg.model.route_flow import POINT_FEATURES, RouteFlowEncoder, airport_index, course_features
from descent_pyg.training.run import build_model
from descent_pyg.training.step import focal_targets
from route_fixtures import overfit, turning_scenes


def _config(root, route_flow: bool) -> Config:
    return Config.from_dict({
        "data": {"data_root": str(root), "airports": ["KMDW"], "scene_stride": 20, "focal": "critical"},
        "sampler": {"forward_depth": {"taxiway": 4, "runway": 4, "hold_line": 4}, "backward_depth": 1},
        "routes": {"num_routes": 6, "num_points": 60},
        "model": {"decoder": "route", "hidden_dim": 32, "num_heads": 2, "motion_layers": 1, "scene_layers": 1,
                  "decoder_depth": 1, "dropout": 0.0, "route_flow": route_flow},
    })


@pytest.fixture(scope="module")
def val_ds(sim_root_4days):
    return AmeliaSceneDataset(_config(sim_root_4days, True), "val")


def test_course_features_describe_position_direction_and_progress():
    world = torch.stack([torch.arange(5.0) * 10.0, torch.zeros(5)], -1).view(1, 1, 5, 2) + 1000.0
    f = course_features(world)
    assert f.shape == (1, 1, 5, POINT_FEATURES)
    assert torch.allclose(f[..., -3:-1], torch.tensor([1.0, 0.0]).expand(1, 1, 5, 2))  # heading along +x
    assert torch.allclose(f[0, 0, :, -1], torch.linspace(0, 1, 5))
    assert not torch.allclose(f[0, 0, 0, :-3], course_features(world + 300.0)[0, 0, 0, :-3])  # it sees where


def test_the_same_world_course_seen_from_two_poses_gives_the_same_token(val_ds):
    """The token is a function of the route on the airfield, not of the frame it is handed in."""
    torch.manual_seed(0)
    enc = RouteFlowEncoder(16).eval()
    batch = next(iter(DataLoader(val_ds, batch_size=3)))
    pts, _ = routes_dense(batch)  # [3, R, M, 2] in the focal frames
    focal = batch[AGENT].focal
    pos, yaw = batch[AGENT].pos[focal], batch[AGENT].yaw[focal]
    world = to_world_t(pts.flatten(1, 2), pos, yaw)
    other = batch.clone()
    new_pos, new_yaw = pos + torch.tensor([250.0, -400.0]), yaw + 0.7
    other[AGENT].pos[focal], other[AGENT].yaw[focal] = new_pos, new_yaw
    seen_from_other = to_local_t(world, new_pos, new_yaw).view_as(pts)
    with torch.no_grad():
        torch.testing.assert_close(enc(seen_from_other, other), enc(pts, batch), atol=1e-4, rtol=1e-4)
        assert not torch.allclose(enc(pts, other), enc(pts, batch), atol=1e-3)  # same frame, other place: differs


def test_unknown_or_missing_airport_is_reported(val_ds):
    item = val_ds[0]
    assert airport_index(Batch.from_data_list([item, item])).tolist() == [5, 5]  # KMDW in core.airports.AIRPORTS
    bad = item.clone()
    bad.airport = "XXXX"
    with pytest.raises(DescentInputError, match="XXXX"):
        airport_index(bad)
    from descent_pyg.training.step import batch_airport_index  # the loss's raster lookup: the same rule

    assert batch_airport_index(Batch.from_data_list([item]), ("KBOS", "KMDW"), torch.device("cpu")).tolist() == [1]
    with pytest.raises(DescentInputError, match="XXXX"):
        batch_airport_index(bad, ("KBOS", "KMDW"), torch.device("cpu"))


def _twin_elsewhere(item, f: int):
    """The same scene moved rigidly 1.5 km away, its focal agent taking the candidate route whose end lies
    farthest from the original ground truth's (at the same progress along it)."""
    twin = item.clone()
    shift, turn = torch.tensor([900.0, -1200.0]), 2.0
    c, s = math.cos(turn), math.sin(turn)
    rot = torch.tensor([[c, -s], [s, c]])
    for store in (twin[AGENT], twin[SEGMENT]):
        store.pos = store.pos @ rot.T + shift
        store.yaw = store.yaw + turn
    fut, mask = item[AGENT].fut[f], item[AGENT].fut_mask[f]
    step = torch.cat([fut[:1, :2], fut[1:, :2] - fut[:-1, :2]]).norm(dim=-1) * mask
    arc = step.cumsum(0)
    pts = item[ROUTE].pts  # [R, M, 2] focal frame
    last = int(mask.nonzero().max())
    end_gap = (pts[:, :, None] - fut[None, None, last, :2]).norm(dim=-1).amin(1)[:, 0]  # [R]
    other = int(end_gap.argmax())
    path = along_route(pts[other][None, None], arc[None, None], torch.zeros(1, 1, len(arc)), 10.0)[0, 0]
    twin[AGENT].fut = twin[AGENT].fut.clone()
    twin[AGENT].fut[f, :, :2] = torch.where(mask[:, None], path, fut[:, :2])
    return twin


@pytest.mark.parametrize("route_flow", [False, True])
def test_only_the_flow_decoder_tells_apart_twins_at_two_places(sim_root_4days, route_flow):
    """Two scenes identical in the aircraft's frame, at two places of the airport, taking different routes: after
    training on both, the decoder with the route-flow embedding gives each its own most confident candidate on
    its own route; the relative-only decoder gives both exactly the same prediction."""
    cfg = _config(sim_root_4days, route_flow)
    found = turning_scenes(AmeliaSceneDataset(cfg, "train"), 1)
    assert found, "the fixture should hold a turning critical agent"
    item = found[0]
    batch = Batch.from_data_list([item, _twin_elsewhere(item, int(item[AGENT].focal.nonzero()[0]))])
    torch.manual_seed(0)
    net = build_model(cfg)
    gt, mask = focal_targets(batch)
    overfit(net, batch, cfg, 60)
    net.eval()
    with torch.no_grad():
        out = net(batch)
    if not route_flow:
        torch.testing.assert_close(out["cand_logits"][0], out["cand_logits"][1], atol=1e-4, rtol=1e-4)
        return
    top = out["cand_loc"][torch.arange(2), out["cand_logits"].argmax(-1)]  # [2, F, 3]: each scene's top candidate
    last = int(mask[0].nonzero().max())
    err = (top[:, last, :2] - gt[:, last, :2]).norm(dim=-1)
    swapped = (top[:, last, :2] - gt.flip(0)[:, last, :2]).norm(dim=-1)
    assert bool((err < swapped).all()), (err, swapped)

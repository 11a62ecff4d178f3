"""Runway state on the route points (sampling/runway_state.py, ``routes.runway_state``): which runways are in use now,
which route points lie on them, and that the route decoder's output depends on it. Real KMDW map, real simulated
scenes and real PyG batches."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch_geometric.data import Batch

from descent_pyg.core.config import Config, RouteConfig
from descent_pyg.core.keys import ROUTE
from descent_pyg.data.dataset import AmeliaSceneDataset
from descent_pyg.maps.airfield import load_airfield
from descent_pyg.sampling.routes import OFF_GRAPH, candidate_routes, route_table
from descent_pyg.sampling.runway_state import (CHANNELS, ON_RUNWAY_M, SPEED_SCALE_MPS, route_runway_state,
                                              runway_occupancy)
from descent_pyg.training.run import build_model

RUNWAY = 1  # segment type of runway segments


@pytest.fixture(scope="module")
def kmdw():
    return load_airfield("KMDW")


def _on_runway(af, runway: int) -> int:
    """A runway segment of ``runway`` away from its ends (its first direction)."""
    seg = af.segments
    ids = np.flatnonzero(seg.runway_id == runway)
    return int(ids[len(ids) // 2])


def test_route_points_carry_the_runway_of_their_segment(kmdw):
    seg = kmdw.segments
    routes = route_table(seg, RouteConfig(num_routes=6, num_points=80))
    near_runway = np.flatnonzero(seg.seg_type == 2)[::40]  # hold lines: their routes run onto runways
    seen_runway = 0
    for s in near_runway:
        pos, yaw = seg.points[s][0], float(seg.heading[s])
        out = candidate_routes(routes, int(s), pos, yaw, 5.0, 50.0)
        assert out.runways.shape == out.kinds.shape == out.points.shape[:2]
        on = out.kinds == RUNWAY
        assert (out.runways[on] >= 0).all() and (out.runways[~on] == -1).all()  # runway id exactly where kind is runway
        assert (out.runways[out.kinds == OFF_GRAPH] == -1).all()
        seen_runway += int(on.any())
    assert seen_runway >= len(near_runway) // 2  # most hold lines lead onto a runway within the routes


def test_occupancy_counts_agents_on_the_runway_and_not_the_focal(kmdw):
    seg = kmdw.segments
    a, b = _on_runway(kmdw, 0), _on_runway(kmdw, 2)
    taxi = int(np.flatnonzero(seg.seg_type == 0)[0])
    normal = np.array([-np.sin(seg.heading[b]), np.cos(seg.heading[b])])
    pos = np.stack([seg.center[a], seg.center[b] + (ON_RUNWAY_M + 30.0) * normal, seg.center[taxi], seg.center[a]])
    cur = np.array([a, b, taxi, a])
    speed = np.array([60.0, 30.0, 8.0, 5.0])
    valid = np.array([True, True, True, True])
    state = runway_occupancy(seg, cur, pos, speed, valid, exclude=3)
    assert state.shape == (int(seg.runway_id.max()) + 1, CHANNELS)
    assert state[0, 0] == 1.0 and state[0, 1] == pytest.approx(60.0 / SPEED_SCALE_MPS)  # agent 0 rolls on runway 0
    assert state[2, 0] == 0.0  # agent 1 is off the centreline beyond ON_RUNWAY_M
    assert state[1].sum() == state[3].sum() == 0.0
    alone = runway_occupancy(seg, cur[3:], pos[3:], speed[3:], valid[3:], exclude=0)
    assert alone.sum() == 0.0  # the focal agent does not occupy its own runway
    gone = runway_occupancy(seg, cur, pos, speed, np.array([False, True, True, True]), exclude=3)
    assert gone[0].sum() == 0.0  # an agent without a current position is not counted


def test_route_points_on_an_occupied_runway_get_its_state():
    runways = np.array([[-1, 0, 0, 1], [2, 2, -1, -1]])
    occupancy = np.zeros((3, CHANNELS), dtype=np.float32)
    occupancy[0] = [1.0, 0.4]
    out = route_runway_state(runways, occupancy)
    assert out.shape == (2, 4, CHANNELS) and out.dtype == np.float32
    np.testing.assert_allclose(out[0, 1:3], [[1.0, 0.4], [1.0, 0.4]])
    assert out[0, 0].sum() == out[0, 3].sum() == out[1].sum() == 0.0


def _config(root, runway_state: bool) -> Config:
    return Config.from_dict({
        "data": {"data_root": str(root), "airports": ["KMDW"], "scene_stride": 10, "focal": "critical"},
        "sampler": {"forward_depth": {"taxiway": 4, "runway": 4, "hold_line": 4}, "backward_depth": 1},
        "routes": {"num_routes": 6, "num_points": 60, "runway_state": runway_state},
        "model": {"decoder": "route", "hidden_dim": 32, "num_heads": 2, "motion_layers": 1, "scene_layers": 1,
                  "decoder_depth": 1, "dropout": 0.0},
    })


def test_scenes_carry_the_state_and_the_decoder_reads_it(sim_root_4days):
    cfg = _config(sim_root_4days, True)
    ds = AmeliaSceneDataset(cfg, "train")
    busy = []
    for i in range(len(ds)):
        item = ds[i]
        state, kind = item[ROUTE].runway_state, item[ROUTE].kind
        assert state.shape == (*kind.shape, CHANNELS)
        assert (state[kind != RUNWAY] == 0).all()  # only runway points carry a state
        if bool((state[..., 0] > 0).any()):
            busy.append(item)
        if len(busy) == 4:
            break
    assert busy, "no scene of the simulated traffic has a route onto an occupied runway"
    torch.manual_seed(0)
    model = build_model(cfg).eval()
    batch = Batch.from_data_list(busy[:4])
    with torch.no_grad():
        out = model(batch)
        batch[ROUTE].runway_state = torch.zeros_like(batch[ROUTE].runway_state)
        free = model(batch)
    assert not torch.allclose(out["cand_logits"], free["cand_logits"])  # the state reaches the confidences
    plain = AmeliaSceneDataset(_config(sim_root_4days, False), "val")[0]
    assert "runway_state" not in plain[ROUTE]
    with pytest.raises(ValueError, match="runway state"):
        model(Batch.from_data_list([plain]))

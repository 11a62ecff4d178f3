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
from descent_pyg.model.route_runway import AHEAD_SCALE_M, runway_ahead
from descent_pyg.sampling.routes import OFF_GRAPH, candidate_routes, route_table
from descent_pyg.core.keys import RUNWAY_STATE_CHANNELS as CHANNELS
from descent_pyg.sampling.runway_state import (SPEED_SCALE_MPS, airfield_zones, last_positions, route_runway_state,
                                              runway_state)
from descent_pyg.training.run import build_model

RUNWAY = 1  # segment type of runway segments


@pytest.fixture(scope="module")
def kmdw():
    return load_airfield("KMDW")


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


def test_runway_zones_follow_the_segments_runway_ids(kmdw):
    zones = airfield_zones(kmdw)
    seg = kmdw.segments
    assert len(zones) == int(seg.runway_id.max()) + 1 == len(kmdw.runways)
    for k in range(len(zones)):  # runway k of the zones is the line of the segments with runway_id k
        on = seg.runway_id == k
        axis, origin = zones.axis[k], zones.origin[k]
        rel = seg.center[on] - origin
        assert np.abs(rel[:, 0] * axis[1] - rel[:, 1] * axis[0]).max() < 5.0
    assert airfield_zones(kmdw) is zones  # built once per airfield


def _along(zones, k: int, arc: float, cross: float = 0.0) -> np.ndarray:
    normal = np.array([-zones.axis[k][1], zones.axis[k][0]])
    return zones.origin[k] + arc * zones.axis[k] + cross * normal


def test_state_counts_users_of_the_runway_and_not_the_focal(kmdw):
    zones = airfield_zones(kmdw)
    start = lambda k: zones.paved[k, 0] + 200.0  # noqa: E731  200 m into the paved runway, before its crossings
    assert all(np.nanmin(zones.cross_at[k]) > start(k) + 300.0 for k in range(3))
    roll = np.stack([_along(zones, 0, start(0)), _along(zones, 0, start(0) + 60.0)])  # rolling at 60 m/s on runway 0
    beside = np.stack([_along(zones, 1, start(1), 120.0)] * 2)  # standing 120 m off runway 1 (beyond a hold line)
    focal = np.stack([_along(zones, 2, start(2))] * 2)  # the focal agent itself on runway 2
    last = np.stack([roll, beside, focal])
    speed, valid = np.array([60.0, 0.0, 5.0]), np.ones(3, dtype=bool)
    state = runway_state(zones, last, speed, valid, exclude=2)
    assert state.shape == (len(zones), CHANNELS)
    assert state[0, 0] == 1.0 and state[0, 1] == 1.0 and state[0, 2] == pytest.approx(60.0 / SPEED_SCALE_MPS)
    assert state[1].sum() == 0.0  # 120 m off runway 1's centreline: not on its strip
    assert state[2, 1] == 0.0  # the excluded focal agent does not occupy its own runway
    crossing = np.isfinite(zones.cross_at[:, 0])  # runways that runway 0's roll runs through
    assert crossing.any()
    for j in np.flatnonzero(crossing):  # in use through the crossing ahead of the roll, not occupied
        assert state[j, 0] == 1.0 and state[j, 1] == 0.0
    gone = runway_state(zones, last, speed, np.array([False, True, True]), exclude=2)
    assert gone[0].sum() == 0.0  # an agent without a current position is not counted


def test_last_positions_are_world_points_and_standing_without_a_previous_step():
    hist = np.zeros((2, 3, 6))
    hist[:, :, 0] = [-10.0, -5.0, 0.0]  # moving +5 m/s along its own x
    mask = np.array([[True, True, True], [True, False, True]])
    pos, yaw = np.array([[100.0, 50.0], [0.0, 0.0]]), np.array([np.pi / 2, 0.0])
    last = last_positions(hist, mask, pos, yaw)
    np.testing.assert_allclose(last[0], [[100.0, 45.0], [100.0, 50.0]], atol=1e-9)  # rotated into the world
    np.testing.assert_allclose(last[1], [[0.0, 0.0], [0.0, 0.0]], atol=1e-9)


def test_route_points_on_an_occupied_runway_get_its_state():
    runways = np.array([[-1, 0, 0, 1], [2, 2, -1, -1]])
    state = np.zeros((3, CHANNELS), dtype=np.float32)
    state[0] = [1.0, 1.0, 0.4]
    out = route_runway_state(runways, state)
    assert out.shape == (2, 4, CHANNELS) and out.dtype == np.float32
    np.testing.assert_allclose(out[0, 1:3], [[1.0, 1.0, 0.4], [1.0, 1.0, 0.4]])
    assert out[0, 0].sum() == out[0, 3].sum() == out[1].sum() == 0.0


def test_runway_ahead_summarises_the_first_runway_in_use_along_each_route():
    state = torch.zeros(1, 3, 10, CHANNELS)
    state[0, 0, 4:7] = torch.tensor([1.0, 1.0, 0.8])  # route 0: an occupied runway from its 5th point
    state[0, 1, 2:4] = torch.tensor([0.0, 0.0, 0.0])  # route 1: a free runway (all zeros)
    state[0, 2, 8:] = torch.tensor([1.0, 0.0, 1.2])  # route 2: in use through a crossing roll, from its 9th point
    out = runway_ahead(state, spacing_m=10.0)
    assert out.shape == (1, 3, 4)
    torch.testing.assert_close(out[0, 0], torch.tensor([1.0, 40.0 / AHEAD_SCALE_M, 1.0, 0.8]))
    torch.testing.assert_close(out[0, 1], torch.tensor([0.0, 100.0 / AHEAD_SCALE_M, 0.0, 0.0]))
    torch.testing.assert_close(out[0, 2], torch.tensor([1.0, 80.0 / AHEAD_SCALE_M, 0.0, 1.2]))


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

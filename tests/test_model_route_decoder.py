"""Route decoder: arc-length geometry, mode selection, real batches with routes, and an overfit probe on
real turning scenes (the modes must take the turns)."""

from __future__ import annotations

import copy

import pytest
import torch
from torch_geometric.loader import DataLoader

from descent_pyg.core.config import Config
from descent_pyg.core.keys import AGENT, ROUTE
from descent_pyg.data.dataset import AmeliaSceneDataset
from descent_pyg.losses import compute_losses
from descent_pyg.model.route_decoder import along_route, select_coverage, select_modes
from descent_pyg.model.route_kinematics import anchor_arcs
from descent_pyg.training.run import build_model
from descent_pyg.training.step import focal_targets
from route_fixtures import overfit_turn_hits, turning_scenes

SPACING = 10.0


def _config(root, **model) -> Config:
    return Config.from_dict({
        "data": {"data_root": str(root), "airports": ["KMDW"], "scene_stride": 20, "focal": "critical"},
        "sampler": {"forward_depth": {"taxiway": 4, "runway": 4, "hold_line": 4}, "backward_depth": 1},
        "routes": {"num_routes": 6, "num_points": 60},
        "model": {"decoder": "route", "hidden_dim": 32, "num_heads": 2, "motion_layers": 1, "scene_layers": 1,
                  "decoder_depth": 1, "dropout": 0.0, "route_goals": False, **model},  # modes from the candidates
    })


@pytest.fixture(scope="module")
def val_ds(sim_root_4days):
    return AmeliaSceneDataset(_config(sim_root_4days), "val")


def test_along_route_interpolates_extrapolates_and_offsets_left():
    x = torch.arange(6, dtype=torch.float32) * SPACING
    corner = torch.stack([torch.cat([x, x.new_full((5,), 50.0)]), torch.cat([torch.zeros(6), (torch.arange(1, 6) * SPACING)])], -1)
    pts = corner.view(1, 1, 11, 2)  # 50 m along x, then 50 m along +y (a left turn)
    arc = torch.tensor([[[5.0, 25.0, -5.0, 70.0, 130.0]]])
    lat = torch.full_like(arc, 2.0)
    out = along_route(pts, arc, lat, SPACING)[0, 0]
    expected = torch.tensor([[5.0, 2.0], [25.0, 2.0], [-5.0, 2.0], [48.0, 20.0], [48.0, 80.0]])
    assert torch.allclose(out, expected, atol=1e-4)


def test_select_modes_suppresses_duplicates_then_fills():
    loc = torch.zeros(1, 5, 3, 2)
    loc[0, :, -1, 0] = torch.tensor([0.0, 1.0, 50.0, 100.0, 101.0])  # candidates 0/1 and 3/4 end together
    logits = torch.tensor([[5.0, 4.0, 3.0, 2.0, 1.0]])
    assert select_modes(loc, logits, 3, 10.0).tolist() == [[0, 2, 3]]
    assert sorted(select_modes(loc, logits, 4, 10.0)[0].tolist()) == [0, 1, 2, 3]  # filled by confidence


def test_select_coverage_takes_the_top_candidate_then_covers_the_other_branch():
    loc = torch.zeros(1, 6, 3, 2)
    # a straight branch (three nearly equal candidates, 60 % of the mass) and a turning one (two, 35 %) plus an
    # unlikely far outlier: the second mode goes to the turning branch, not to the outlier or a straight duplicate
    loc[0, :, -1] = torch.tensor([[300.0, 0.0], [305.0, 0.0], [295.0, 0.0], [200.0, 150.0], [205.0, 150.0], [0.0, -900.0]])
    p = torch.tensor([[0.25, 0.2, 0.15, 0.2, 0.15, 0.05]])
    index, mode_logits = select_coverage(loc, p.log(), 2)
    assert index[0, 0] == 0 and int(index[0, 1]) in (3, 4)
    assert torch.allclose(mode_logits.exp().sum(-1), torch.ones(1))  # every candidate's mass goes to a mode
    assert torch.allclose(mode_logits.exp()[0], torch.tensor([0.65, 0.35]), atol=1e-5)  # the outlier joins mode 0
    index, _ = select_coverage(loc, p.log(), 6)
    assert sorted(index[0].tolist()) == list(range(6))


def test_lateral_weight_gives_a_side_branch_a_mode_before_another_distance():
    """Most mass ends on the heading line at 200 / 300 / 400 m, a little on a branch 40 m to the side: with plain
    distances the second mode goes further along the heading; with sideways distances weighted, to the branch."""
    loc = torch.zeros(1, 4, 3, 2)
    loc[0, :, -1] = torch.tensor([[300.0, 0.0], [200.0, 0.0], [400.0, 0.0], [280.0, -40.0]])
    p = torch.tensor([[0.4, 0.2, 0.2, 0.2]])
    plain, _ = select_coverage(loc, p.log(), 2)
    weighted, mode_logits = select_coverage(loc, p.log(), 2, lateral_weight=3.0)
    assert plain[0, 0] == weighted[0, 0] == 0
    assert int(plain[0, 1]) in (1, 2) and int(weighted[0, 1]) == 3
    assert torch.allclose(mode_logits.exp()[0], torch.tensor([0.8, 0.2]), atol=1e-5)


def test_miss_penalty_covers_a_side_goal_the_distances_alone_leave_out():
    """Mass on the heading line at 150 / 300 / 450 m and 0.2 on a goal 60 m to the side (beyond the lateral hit's
    25 m): by distance the second mode goes 150 m along the heading (saves 0.2 * 150 m against 0.2 * 60 m); with a
    150 m penalty for a goal left laterally uncovered, to the side goal (saves 0.2 * 210 m). Goals on the heading
    line are laterally covered by the first mode, so their distances stay plain."""
    loc = torch.zeros(1, 4, 3, 2)
    loc[0, :, -1] = torch.tensor([[300.0, 0.0], [150.0, 0.0], [450.0, 0.0], [300.0, 60.0]])
    p = torch.tensor([[0.4, 0.2, 0.2, 0.2]])
    plain, _ = select_coverage(loc, p.log(), 2)
    penalised, mode_logits = select_coverage(loc, p.log(), 2, miss_penalty_m=150.0)
    assert plain[0, 0] == penalised[0, 0] == 0
    assert int(plain[0, 1]) in (1, 2) and int(penalised[0, 1]) == 3
    assert torch.allclose(mode_logits.exp()[0], torch.tensor([0.8, 0.2]), atol=1e-5)  # mass by plain distance
    loc[0, 3, -1, 1] = 20.0  # within 25 m of the heading line: covered, no penalty, the distances decide again
    again, _ = select_coverage(loc, p.log(), 2, miss_penalty_m=150.0)
    assert int(again[0, 1]) in (1, 2)


def test_real_batch_candidates_modes_and_loss(val_ds):
    cfg = val_ds.cfg
    torch.manual_seed(0)
    net = build_model(cfg).eval()
    batch = next(iter(DataLoader(val_ds, batch_size=6)))
    assert batch[ROUTE].pts.shape == (6 * 7, 60, 2)
    out = net(batch)
    assert out["cand_loc"].shape == (6, 14, 50, 3) and out["loc"].shape == (6, 4, 50, 3)  # 7 routes x 2 speed slots
    rows = torch.arange(6)[:, None]
    assert torch.equal(out["loc"], out["cand_loc"][rows, out["mode_index"]])
    assert torch.allclose(out["logits"].exp().sum(-1), torch.ones(6), atol=1e-5)  # mode probabilities: candidate mass
    assert all(len(set(r.tolist())) == 4 for r in out["mode_index"])
    gt, mask = focal_targets(batch)
    losses = compute_losses(out, gt, mask, cfg.loss)
    losses["total"].backward()
    assert bool(torch.isfinite(losses["total"])) and net.decoder.route_mlp[0].weight.grad.abs().sum() > 0


def test_silent_heads_move_every_candidate_along_its_route_and_mirror_with_it(val_ds):
    """With the speed and lateral heads silent, candidate c moves along route c // 2 by its slot's kinematic
    anchor (the current speed, or towards the slot's target speed, under the route's curvature limit), so
    mirroring the routes mirrors the candidates: the map's branches reach the output."""
    torch.manual_seed(0)
    net = build_model(val_ds.cfg).eval()
    for head in (net.decoder.speed, net.decoder.lateral):
        torch.nn.init.zeros_(head[-1].weight)
        torch.nn.init.zeros_(head[-1].bias)
    batch = next(iter(DataLoader(val_ds, batch_size=4)))
    out = net(batch)
    agent = batch[AGENT]
    speed = torch.where(agent.hist_mask[agent.focal, -1], agent.hist[agent.focal, -1, 3], torch.zeros(4))
    routes = batch[ROUTE].pts.view(4, 7, 60, 2)
    arc = anchor_arcs(routes, speed, SPACING, 50, net.decoder.anchors).flatten(1, 2)  # [4, 14, 50]: 2 slots a route
    expected = along_route(routes.repeat_interleave(2, dim=1), arc, torch.zeros(4, 14, 50), SPACING)
    assert torch.allclose(out["cand_loc"][..., :2], expected, atol=1e-3)
    batch[ROUTE].pts = batch[ROUTE].pts * torch.tensor([1.0, -1.0])
    mirrored = net(batch)
    # float32 heading noise moves a curvature cap by ~1e-3 m/s: allow 1e-4 of the distance (0.2 m at 2 km)
    assert torch.allclose(mirrored["cand_loc"][..., 1], -out["cand_loc"][..., 1], atol=1e-3, rtol=1e-4)


@pytest.mark.parametrize("route_flow", [None, True])
def test_the_default_decoder_predicts_the_same_wherever_the_airfield_lies(sim_root_4days, route_flow):
    """Rotating and shifting whole real scenes in the airport frame leaves the default route decoder's goals and
    modes as they were (everything it reads is relative to the aircraft); with the route flows
    (``model.route_flow: true``), which read a route's course in the airport frame, they change."""
    from torch_geometric.data import Batch
    from scene_fixtures import move_scene
    extra = {} if route_flow is None else {"route_flow": route_flow}
    cfg = _config(sim_root_4days, route_goals=True, **extra)
    assert cfg.model.route_flow is (route_flow is True)  # None: the default, without the flows
    ds = AmeliaSceneDataset(cfg, "val")
    torch.manual_seed(0)
    net = build_model(cfg).eval()
    scenes = [ds[i] for i in range(4)]
    moved = [move_scene(sc, angle=0.7 + i, shift=(1800.0, -900.0)) for i, sc in enumerate(scenes)]
    with torch.no_grad():
        ref, mov = net(Batch.from_data_list(scenes)), net(Batch.from_data_list(moved))
    same = all(torch.allclose(mov[k], ref[k], atol=1e-3, rtol=1e-4) for k in ("goal_logits", "loc", "logits"))
    assert same is (route_flow is None)


def test_a_standing_agent_has_a_candidate_that_holds_still(val_ds):
    """A focal agent slower than STANDING_MPS: the heading line's keep-current-speed candidate (candidate 0) stays
    at the agent's position for the whole horizon, whatever the (random, untrained) residual heads say; the other
    candidates follow their heads, and the 10 m/s slots set off."""
    standing = []
    for i in range(len(val_ds)):
        item = val_ds[i]
        a = item[AGENT]
        f = int(a.focal.nonzero()[0])
        if bool(a.hist_mask[f, -1]) and float(a.hist[f, -1, 3]) < 0.1:
            standing.append(item)
        if len(standing) == 3:
            break
    assert standing, "the fixture should hold standing critical agents"
    torch.manual_seed(0)
    cfg = copy.deepcopy(val_ds.cfg)
    cfg.routes.stay_candidate = True
    net = build_model(cfg).eval()
    torch.nn.init.normal_(net.decoder.speed[-1].weight, std=0.1)  # make the residual heads loud
    torch.nn.init.normal_(net.decoder.lateral[-1].weight, std=0.1)
    batch = next(iter(DataLoader(standing, batch_size=len(standing))))
    with torch.no_grad():
        out = net(batch)
    n = len(standing)
    start = batch[ROUTE].pts.view(n, 7, 60, 2)[:, :, 0]  # [n, R, 2]
    stay = out["cand_loc"][:, 0, :, :2]  # [n, F, 2]
    assert torch.allclose(stay, start[:, :1].expand_as(stay), atol=1e-4) and float(start[:, 0].norm(dim=-1).max()) < 1.0
    others = out["cand_loc"][:, 2::2, :, :2]  # keep slots of the graph routes: moved by their residuals
    assert float((others - start[:, 1:, None]).norm(dim=-1).amax()) > 1.0
    # the 10 m/s slots set off (tens of metres even on a route that turns tightly at once, under loud random residuals)
    assert float((out["cand_loc"][:, 1::2, -1, :2] - start).norm(dim=-1).min()) > 25.0
    cfg.routes.stay_candidate = False  # off (the default): candidate 0 follows its residual like the others
    free = build_model(cfg).eval()
    free.load_state_dict(net.state_dict())
    with torch.no_grad():
        moved = free(batch)["cand_loc"][:, 0, :, :2]
    assert float((moved - start[:, :1]).norm(dim=-1).amax()) > 1.0


def test_overfit_on_turning_scenes_predicts_the_turns(sim_root_4days):
    """A small route model trained on a few real turning scenes ends a mode on the side and at the lateral
    offset of each turn (within max(25 m, 30 %) at the last valid step): turns reach the output."""
    cfg = _config(sim_root_4days)
    turning = turning_scenes(AmeliaSceneDataset(cfg, "train"), 8)
    assert len(turning) >= 4, "the fixture should hold turning critical agents"
    hit, gt_y, pred_y = overfit_turn_hits(cfg, turning)
    assert hit.float().mean() >= 0.75, (gt_y, pred_y)

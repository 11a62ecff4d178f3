"""Goal distribution of the route decoder (``model.route_goals``): the arc bins, the ground truth's goal, the
stretched speed profiles, real batches with the joint goal head, and an overfit probe on real turning scenes."""

from __future__ import annotations

import pytest
import torch
from torch_geometric.loader import DataLoader

from descent_pyg.core.config import Config
from descent_pyg.core.errors import DescentInputError
from descent_pyg.core.keys import ROUTE
from descent_pyg.data.dataset import AmeliaSceneDataset
from descent_pyg.losses import compute_losses
from descent_pyg.losses.goal_target import goal_target_loss, nearest_goal
from descent_pyg.losses.route_assignment import polyline_distance
from descent_pyg.model.route_goals import GOAL_POINT_FEATURES, goal_arcs, goal_features, nearest_slot, rescaled_arcs
from descent_pyg.training.run import build_model
from descent_pyg.training.step import focal_targets
from route_fixtures import overfit_turn_hits, turning_scenes


def _config(root) -> Config:
    return Config.from_dict({
        "data": {"data_root": str(root), "airports": ["KMDW"], "scene_stride": 20, "focal": "critical"},
        "sampler": {"forward_depth": {"taxiway": 4, "runway": 4, "hold_line": 4}, "backward_depth": 1},
        "routes": {"num_routes": 6, "num_points": 60},
        "model": {"decoder": "route", "route_goals": True, "hidden_dim": 32, "num_heads": 2, "motion_layers": 1,
                  "scene_layers": 1, "decoder_depth": 1, "dropout": 0.0},
    })


@pytest.fixture(scope="module")
def val_ds(sim_root_4days):
    return AmeliaSceneDataset(_config(sim_root_4days), "val")


def test_goals_without_route_assignment_are_refused_at_config_load():
    raw = {"model": {"decoder": "route", "route_goals": True}, "loss": {"route_assign_tol_m": None}}
    with pytest.raises(DescentInputError, match="route_assign_tol_m") as err:
        Config.from_dict(raw, source="goals.yaml")
    assert "goals.yaml" in str(err.value)
    raw["model"]["route_goals"] = False
    assert Config.from_dict(raw).loss.route_assign_tol_m is None  # the candidates alone may still pick by displacement


@pytest.mark.parametrize("value", [0.0, -1.0, float("nan"), float("inf")])
def test_a_bad_lateral_weight_of_the_goal_selection_names_the_field(value):
    with pytest.raises(DescentInputError, match="model.goal_lateral_weight"):
        Config.from_dict({"model": {"goal_lateral_weight": value}}, source="w.yaml")


@pytest.mark.parametrize("value", [-1.0, float("nan"), float("inf")])
def test_a_bad_miss_penalty_of_the_goal_selection_names_the_field(value):
    with pytest.raises(DescentInputError, match="model.goal_miss_penalty_m") as err:
        Config.from_dict({"model": {"goal_miss_penalty_m": value}}, source="m.yaml")
    assert "m.yaml" in str(err.value)


@pytest.mark.parametrize("value", [0.0, -100.0, float("nan"), float("inf")])
def test_a_bad_goal_reach_names_the_field(value):
    with pytest.raises(DescentInputError, match="model.goal_max_arc_m") as err:
        Config.from_dict({"model": {"goal_max_arc_m": value}}, source="r.yaml")
    assert "r.yaml" in str(err.value)
    assert Config.from_dict({"model": {"goal_max_arc_m": None}}).model.goal_max_arc_m is None  # the route's end


def test_a_goal_prune_below_the_mode_count_names_the_field():
    with pytest.raises(DescentInputError, match="model.goal_prune"):
        Config.from_dict({"model": {"goal_prune": 3}}, source="m.yaml")  # fewer goals than the 4 modes


def test_goal_arcs_are_fine_near_and_relative_far():
    c = goal_arcs(1590.0)
    width = c[1:] - c[:-1]
    assert float(c[0]) == 0.0 and float(c[-1]) == 1590.0 and bool((width > 0).all())
    near = c[:-1] < 125.0  # steps from centres below fine_m / growth are fine_m wide
    assert torch.allclose(width[near], torch.full_like(width[near], 10.0))
    far = width[~near][:-1] / c[:-1][~near][:-1]  # the last bin is cut at the route's end
    assert torch.allclose(far, torch.full_like(far, 0.08), atol=1e-4)


def test_goal_target_is_the_nearest_goal_on_each_route():
    """Goals along a route 100 m east then north and along one straight east: a ground-truth end 4 m off the
    first route's second leg, 40 m up it, targets that route's goal at (100, 40) and the straight one's (100, 0)."""
    along = torch.arange(0, 200, 10.0)
    bend = torch.where(along[:, None] <= 100, torch.stack([along, torch.zeros(20)], -1),
                       torch.stack([torch.full((20,), 100.0), along - 100], -1))
    straight = torch.stack([along, torch.zeros(20)], -1)
    goal_xy = torch.stack([bend, straight])[None]  # [1, 2, 20, 2]
    assert nearest_goal(goal_xy, torch.tensor([[104.0, 40.0]])).tolist() == [[14, 10]]
    logits = torch.zeros(1, 2, 20)
    logits[0, 0, 14] = 3.0
    loss = goal_target_loss(logits, goal_xy, torch.tensor([[True, False]]), torch.tensor([[104.0, 40.0]]))
    assert float(loss[0]) == pytest.approx(-float(logits.flatten(1).log_softmax(-1)[0, 14]), rel=1e-5)


def test_goal_loss_spreads_over_the_routes_followed():
    """Two routes that coincide: the target's mass is their goals' summed probability, a third route's does not count."""
    logits = torch.zeros(1, 3, 5)
    logits[0, 0, 2] = logits[0, 1, 2] = 2.0
    pts = torch.stack([torch.arange(0, 50, 10.0), torch.zeros(5)], -1).expand(1, 3, 5, 2).clone()
    pts[0, 2, :, 1] = torch.arange(0, 50, 10.0)  # the third route turns off
    both = goal_target_loss(logits, pts, torch.tensor([[True, True, False]]), torch.tensor([[21.0, 0.0]]))
    p = logits.flatten(1).softmax(-1)[0]
    assert float(both[0]) == pytest.approx(-float((p[2] + p[7]).log()), rel=1e-5)
    one = goal_target_loss(logits, pts, torch.tensor([[True, False, False]]), torch.tensor([[21.0, 0.0]]))
    assert float(one[0]) > float(both[0])


def test_rescaled_profiles_end_at_their_goals():
    arc = torch.tensor([[[1.0, 3.0, 6.0, 10.0], [0.0, 0.1, 0.1, 0.2]]])  # a moving candidate, one that barely moves
    out = rescaled_arcs(arc, torch.tensor([[20.0, 40.0]]))
    assert torch.allclose(out[0, 0], torch.tensor([2.0, 6.0, 12.0, 20.0]))  # the same shape, stretched
    assert torch.allclose(out[0, 1], 40.0 * (torch.arange(1, 5.0) / 4) ** 2)  # a constant acceleration from standing
    assert torch.equal(rescaled_arcs(arc, torch.zeros(1, 2)), torch.zeros(1, 2, 4))  # goal 0: stays put
    slot = nearest_slot(torch.tensor([[[5.0, 300.0], [5.0, 300.0]]]), torch.tensor([[10.0, 150.0]]))
    assert slot.tolist() == [[0, 1]]  # log ratios: 10 m is nearer 5 m, 150 m nearer 300 m


def test_goal_features_describe_each_goal_point():
    """On a route that runs 200 m of taxiway and then turns left onto a runway: each goal's kind, direction, point,
    arc and runway share are those of its place on the route."""
    arc = torch.arange(60, dtype=torch.float32) * 10.0
    xy = torch.where((arc <= 200)[:, None], torch.stack([arc, torch.zeros(60)], -1),
                     torch.stack([torch.full((60,), 200.0), arc - 200.0], -1))  # along x, then along y
    kind = (arc > 200).long()  # taxiway, then runway
    centres = goal_arcs(590.0)
    goal_xy = xy[(centres / 10).round().long()]
    f = goal_features(xy[None, None], kind[None, None], centres, goal_xy[None, None], 10.0)[0, 0]
    assert f.shape == (len(centres), GOAL_POINT_FEATURES)
    at = lambda m: int((centres - m).abs().argmin())  # noqa: E731
    assert f[at(100), :4].tolist() == [1, 0, 0, 0] and f[at(300), :4].tolist() == [0, 1, 0, 0]
    assert torch.allclose(f[at(100), 4:6], torch.tensor([1.0, 0.0])) and torch.allclose(f[at(300), 4:6], torch.tensor([0.0, 1.0]))
    assert torch.allclose(f[at(300), 6:8], torch.tensor([2.0, 1.0]))  # (200, 100) m / 100
    assert abs(float(f[at(300), 9]) - 10 / 31) < 1e-6  # points 21..30 of 0..30 on the runway
    assert abs(float(f[at(300), 8]) - float(torch.log1p(centres[at(300)] / 100.0))) < 1e-6  # log arc
    assert float(f[at(0), 8]) == 0.0 and float(f[at(300), 8]) > float(f[at(100), 8])


@pytest.mark.parametrize("point_features", [False, True])
def test_real_batch_goal_modes_follow_their_routes(val_ds, point_features):
    """Untrained, on real batches: the joint goal head scores every route x bin, each mode ends on its goal's
    route or the straight continuation of its last piece (exactly, with the lateral head silent) at its goal's arc
    length, its probability is the goals' covered
    mass, and the goal term of the loss trains the goal head (and, with ``model.goal_point_features``, the goals'
    own term)."""
    torch.manual_seed(0)
    cfg = val_ds.cfg
    cfg = Config.from_dict({**cfg.to_dict(), "model": {**cfg.to_dict()["model"], "goal_point_features": point_features}})
    net = build_model(cfg)
    assert (net.decoder.goal_point is not None) == point_features
    torch.nn.init.zeros_(net.decoder.lateral[-1].weight)
    torch.nn.init.zeros_(net.decoder.lateral[-1].bias)
    batch = next(iter(DataLoader(val_ds, batch_size=6)))
    out = net(batch)
    a = out["goal_xy"].shape[2]
    assert out["goal_logits"].shape == (6, 7, a) and out["loc"].shape == (6, 4, 50, 3)
    assert torch.allclose(out["logits"].exp().sum(-1), torch.ones(6), atol=1e-5)
    routes = batch[ROUTE].pts.view(6, 7, 60, 2)
    rows = torch.arange(6)[:, None]
    route = out["mode_index"] // 2  # the candidate whose profile a mode stretches runs along the goal's route
    end = out["loc"][:, :, -1, :2]  # [6, 4, 2]
    on = routes[rows, route].flatten(0, 1)[:, None]  # [24, 1, 60, 2]
    reach = float(net.decoder.goal_centres[-1])  # past the route's end, its last piece continues straight
    assert reach == cfg.model.goal_max_arc_m > 59 * cfg.routes.spacing_m
    tangent = on[..., -1, :] - on[..., -2, :]
    on = torch.cat([on, on[..., -1:, :] + (reach / cfg.routes.spacing_m) * tangent.unsqueeze(-2)], dim=-2)
    dist = polyline_distance(on, end.detach().flatten(0, 1)[:, None])
    assert float(dist.amin(-1).max()) < 1e-3
    goals = out["goal_xy"][rows, route]  # [6, 4, A, 2]: each mode ends on one of its route's goal points
    assert float((goals - end.detach()[:, :, None]).norm(dim=-1).amin(-1).max()) < 1e-3
    gt, mask = focal_targets(batch)
    losses = compute_losses(out, gt, mask, val_ds.cfg.loss)
    assert float(losses["goal"]) > 0 and bool(torch.isfinite(losses["total"]))
    losses["total"].backward()
    assert net.decoder.goal[-1].weight.grad.abs().sum() > 0
    if point_features:
        assert net.decoder.goal_point[-1].weight.grad.abs().sum() > 0


def test_overfit_goals_on_turning_scenes_predicts_the_turns(sim_root_4days):
    """A small goal model trained on a few real turning scenes ends a mode at the lateral offset of each turn."""
    cfg = _config(sim_root_4days)
    turning = turning_scenes(AmeliaSceneDataset(cfg, "train"), 8)
    assert len(turning) >= 4, "the fixture should hold turning critical agents"
    hit, gt_y, pred_y = overfit_turn_hits(cfg, turning)
    assert hit.float().mean() >= 0.75, (gt_y, pred_y)

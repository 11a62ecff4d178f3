"""Branch hit rate and mode diversity on the real KMDW segment graph (trajectories that follow real branches)."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from descent_pyg.baselines.map_following import path_positions
from descent_pyg.core.geometry import to_local, wrap_angle
from descent_pyg.maps.airfield import load_airfield
from descent_pyg.reports.branch_misses import REJOIN_M, ahead_within, branch_misses, miss_kind
from descent_pyg.training.topology import SegmentGraph, TopologyScorer, junction_event

REPO = Path(__file__).resolve().parents[1]
STEP_M = 5.0  # 5 m/s at 1 Hz


@pytest.fixture(scope="module")
def kmdw():
    af = load_airfield("KMDW")
    return af, SegmentGraph.of(af)


def _route(af, g: SegmentGraph, first: list, need_m: float = 320.0) -> list:
    """``first`` continued along the straightest successor until ``need_m`` metres."""
    seg, path = af.segments, list(first)
    while seg.length[path].sum() < need_m and g.succ[path[-1]]:
        nxt = sorted(g.succ[path[-1]] - set(path), key=lambda s: abs(wrap_angle(seg.heading[s] - seg.heading[path[-1]])))
        if not nxt:
            break
        path.append(nxt[0])
    return path


def _junction(af, g: SegmentGraph) -> tuple:
    """A real taxiway junction with a straight (< 20 deg) and a sharp (> 60 deg) branch, all >= 15 m long."""
    seg = af.segments
    for a in range(len(seg)):
        if g.out_degree[a] < 2 or seg.length[a] < 15 or seg.seg_type[a] != 0:
            continue
        turn = {s: abs(math.degrees(wrap_angle(seg.heading[s] - seg.heading[a]))) for s in g.succ[a] if seg.length[s] >= 15}
        straight = [s for s, d in turn.items() if d < 20]
        sharp = [s for s, d in turn.items() if d > 60]
        if straight and sharp:
            return a, straight[0], sharp[0]
    raise AssertionError("KMDW has no such junction")


def _focal(af, path: list, steps: int = 50, noise_m: float = 0.0) -> tuple:
    """Focal pose at the start of ``path`` and ``steps`` positions along it in the focal frame ``[F, 3]``."""
    pts = af.segments.points[path[0]]
    pos, yaw = pts[0], math.atan2(*(pts[1] - pts[0])[::-1])
    world = path_positions(af, path, pos, STEP_M * np.arange(1, steps + 1))
    world = world + np.random.default_rng(0).normal(0.0, noise_m, world.shape)
    local = to_local(world[None], pos[None], np.array([yaw]))[0]
    return pos, yaw, torch.from_numpy(np.pad(local, ((0, 0), (0, 1)))).float()


def _score(scorer, pos, yaw, gt, modes, mask=None) -> dict:
    out = {"loc": torch.stack(modes)[None], "focal_pos": torch.tensor(pos)[None].float(),
           "focal_yaw": torch.tensor([yaw]).float()}
    mask = torch.ones(1, gt.shape[0], dtype=torch.bool) if mask is None else mask
    return {k: v.item() for k, v in scorer(out, gt[None], mask, ["KMDW"]).items()}


def test_hit_miss_and_diversity_at_a_real_junction(kmdw):
    af, g = kmdw
    a, straight, sharp = _junction(af, g)
    turn_route, straight_route = _route(af, g, [a, sharp]), _route(af, g, [a, straight])
    pos, yaw, gt = _focal(af, turn_route, noise_m=1.0)  # the aircraft turns (sensor noise 1 m)
    _, _, on_turn = _focal(af, turn_route)
    _, _, on_straight = _focal(af, straight_route)
    scorer = TopologyScorer({"KMDW": af})
    assert _score(scorer, pos, yaw, gt, [on_straight, on_turn]) == {"branch_hit": 1.0, "mode_diversity": 1.0}
    assert _score(scorer, pos, yaw, gt, [on_straight, on_straight]) == {"branch_hit": 0.0, "mode_diversity": 0.0}
    slow = on_turn * 0.02  # a mode that stays before the junction takes no branch
    assert _score(scorer, pos, yaw, gt, [on_turn, slow]) == {"branch_hit": 1.0, "mode_diversity": 0.0}


def test_scene_without_junction_is_not_counted(kmdw):
    af, g = kmdw
    scorer = TopologyScorer({"KMDW": af})
    chain = next(p for p in (_route(af, g, [s], 80.0) for s in range(len(af.segments)) if g.out_degree[s] == 1)
                 if all(g.out_degree[q] == 1 for q in p[:-1]) and af.segments.length[p[:-1]].sum() >= 70.0)
    pos, yaw, gt = _focal(af, chain)
    mask = torch.zeros(1, 50, dtype=torch.bool)
    mask[0, :12] = True  # 60 m along segments with one successor each
    res = _score(scorer, pos, yaw, gt, [gt, gt * 0.5], mask)
    assert math.isnan(res["branch_hit"]) and math.isnan(res["mode_diversity"])
    still = torch.zeros_like(gt)
    res = _score(scorer, pos, yaw, still, [gt, still])
    assert math.isnan(res["branch_hit"])


def test_junction_event_tolerates_one_skipped_segment():
    g = SegmentGraph([frozenset({1}), frozenset({2, 3}), frozenset(), frozenset({4}), frozenset()],
                     np.array([1, 2, 0, 1, 0]))
    assert junction_event([0, 1, 3], g) == (1, 3)
    assert junction_event([0, 3], g) == (1, 3)   # 1 skipped: the junction is 1, the branch 3
    assert junction_event([1, 4], g) == (1, 3)   # 3 skipped: branch = first hop
    assert junction_event([0, 2], g) == (1, 2)   # 0 has one successor: the junction is the skipped 1
    assert junction_event([0, 4, 3, 4], g) is None  # 0 -/-> 4 in two hops, 3 -> 4 is no junction


def _twins(af, g: SegmentGraph) -> tuple:
    """A real junction with two branches that meet again within 60 m (a fillet and the corner it cuts, or two
    parallel pieces), and a third segment on the rejoined line."""
    seg = af.segments
    for a in range(len(seg)):
        if g.out_degree[a] < 2 or seg.seg_type[a] != 0:
            continue
        for b1 in sorted(g.succ[a]):
            for b2 in sorted(g.succ[a] - {b1}):
                both = ahead_within(g, seg.length, b1, REJOIN_M) & ahead_within(g, seg.length, b2, REJOIN_M)
                if both:
                    return a, b1, b2
    raise AssertionError("KMDW has no rejoining branches")


def test_branch_misses_by_kind_at_real_junctions(kmdw, tmp_path):
    """The report's miss kinds on KMDW: a mode on the other branch of a real junction is ``other_branch``, modes that
    stay short ``elsewhere``, a mode on a branch that rejoins the ground truth's ``twin``; the tool prints the same."""
    af, g = kmdw
    a, straight, sharp = _junction(af, g)
    assert miss_kind([a, sharp], [[a, sharp]], g, af.segments.length) == "hit"
    assert miss_kind([a, sharp], [[a, straight]], g, af.segments.length) == "other_branch"
    assert miss_kind([a, sharp], [[a], []], g, af.segments.length) == "elsewhere"
    assert miss_kind([a], [[a]], g, af.segments.length) == "none"
    j, b1, b2 = _twins(af, g)
    assert miss_kind([j, b1], [[j, b2]], g, af.segments.length) == "twin"
    # End to end on trajectories: ground truth on the sharp branch; scene 0 hit, 1 other branch, 2 short.
    turn_route, straight_route = _route(af, g, [a, sharp]), _route(af, g, [a, straight])
    pos, yaw, gt = _focal(af, turn_route)
    _, _, on_turn = _focal(af, turn_route)
    _, _, on_straight = _focal(af, straight_route)
    loc = torch.stack([torch.stack([on_turn, on_straight]), torch.stack([on_straight, on_straight]),
                       torch.stack([on_turn * 0.02, on_turn * 0.01])]).numpy()
    pred = {"loc": loc, "gt": np.repeat(gt.numpy()[None], 3, 0), "mask": np.ones((3, 50), bool),
            "focal_pos": np.repeat(np.asarray(pos, np.float32)[None], 3, 0), "focal_yaw": np.full(3, yaw, np.float32),
            "airport": np.array(["KMDW"] * 3), "operation": np.array(["taxiing"] * 3)}
    res = branch_misses(pred, {"KMDW": af})
    assert res["all"]["junction_scenes"] == 3 and res["all"]["branch_hit"] == pytest.approx(1 / 3)
    assert res["all"]["other_branch"] == pytest.approx(1 / 3) and res["all"]["elsewhere"] == pytest.approx(1 / 3)
    assert res["taxiing"] == res["all"]
    path = tmp_path / "pred.npz"
    np.savez(path, **pred)
    run = subprocess.run([sys.executable, str(REPO / "tools" / "branch_misses.py"), "--predictions", str(path), "--json"],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr[-2000:]
    assert json.loads(run.stdout)["all"]["branch_hit"] == pytest.approx(1 / 3)
    del pred["operation"]
    np.savez(path, **pred)
    bad = subprocess.run([sys.executable, str(REPO / "tools" / "branch_misses.py"), "--predictions", str(path)],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode != 0 and "operation" in bad.stderr and "pred.npz" in bad.stderr

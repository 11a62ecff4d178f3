"""Candidate routes on the real KMDW map: shapes, start at the agent, follow the graph, cover the branches, drop the
branches a fast roll cannot take; the route-coverage tool on simulated data."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import tiny_config_dict

from descent_pyg.core.config import Config, RouteConfig
from descent_pyg.core.errors import DescentInputError
from descent_pyg.core.geometry import point_segment_distance, to_world
from descent_pyg.core.keys import RUNWAY
from descent_pyg.maps.airfield import load_airfield
from descent_pyg.reports.route_coverage import route_coverage
from descent_pyg.sampling.routes import OFF_GRAPH, RouteTable, candidate_routes, reachable_turn, route_table

CFG = RouteConfig(num_routes=6, num_points=60)


@pytest.fixture(scope="module")
def kmdw():
    return load_airfield("KMDW")


@pytest.fixture(scope="module")
def routes(kmdw):
    return route_table(kmdw.segments, CFG)


def _junction(af, min_branches=2):
    """A taxiway segment whose successors part (>= min_branches of them, turning differently)."""
    seg = af.segments
    counts = np.bincount(seg.succ[0], minlength=len(seg.length))
    for s in np.flatnonzero((counts >= min_branches) & (seg.seg_type == 0)):
        nxt = seg.succ[1][seg.succ[0] == s]
        if np.ptp(np.abs(np.angle(np.exp(1j * (seg.heading[nxt] - seg.heading[s]))))) > 0.5:
            return int(s), nxt
    raise AssertionError("no junction found")


def test_shapes_heading_line_and_start_at_the_agent(kmdw, routes):
    s, _ = _junction(kmdw)
    pos, yaw = kmdw.segments.points[s][3], float(kmdw.segments.heading[s])
    pts, kind = candidate_routes(routes, s, pos, yaw, 6.0, 50.0)
    assert pts.shape == (CFG.num_routes + 1, CFG.num_points, 2) and kind.shape == pts.shape[:2]
    arcs = np.arange(CFG.num_points) * CFG.spacing_m
    np.testing.assert_allclose(pts[0, :, 0], arcs, atol=1e-3)  # row 0: the heading line, in the agent frame
    np.testing.assert_allclose(pts[0, :, 1], 0.0, atol=1e-3)
    assert (kind[0] == OFF_GRAPH).all()
    np.testing.assert_allclose(pts[:, 0], 0.0, atol=1e-3)  # every route starts at the agent
    again = candidate_routes(routes, s, pos, yaw, 6.0, 50.0)
    assert np.array_equal(again[0], pts) and np.array_equal(again[1], kind)  # cached paths, same answer


def test_graph_routes_lie_on_the_graph_and_take_every_branch(kmdw, routes):
    s, nxt = _junction(kmdw)
    pos, yaw = kmdw.segments.points[s][0], float(kmdw.segments.heading[s])
    pts, kind = candidate_routes(routes, s, pos, yaw, 6.0, 50.0)
    world = to_world(pts[1:], pos[None], np.array([yaw]))  # [C-1, M, 2]
    on_graph = world[kind[1:] != OFF_GRAPH]
    a, b = kmdw.segments.points[:, :-1].reshape(-1, 2), kmdw.segments.points[:, 1:].reshape(-1, 2)
    dist = np.array([point_segment_distance(p[None], a, b).min() for p in on_graph])
    assert np.percentile(dist, 99) < 3.0, "route points off the centrelines"
    for b in nxt:  # each branch's midpoint is passed by some route
        mid = kmdw.segments.points[b][len(kmdw.segments.points[b]) // 2]
        gap = np.linalg.norm(world - mid, axis=-1).min(axis=1)  # [C-1]
        assert gap.min() < 6.0, f"branch {b} not covered"


def test_far_from_the_graph_only_the_heading_line(kmdw, routes):
    s, _ = _junction(kmdw)
    pos = kmdw.segments.points[s][0] + np.array([2000.0, 2000.0])
    pts, kind = candidate_routes(routes, s, pos, 0.3, 60.0, 50.0)
    assert np.allclose(pts, pts[:1]) and (kind == OFF_GRAPH).all()


def test_heading_line_only_away_from_the_graph_when_asked(kmdw, routes):
    s, _ = _junction(kmdw)
    pos, yaw = kmdw.segments.points[s][3], float(kmdw.segments.heading[s])
    off = RouteTable(kmdw.segments, dataclasses.replace(CFG, heading_line_on_graph=False))
    pts, kind = candidate_routes(off, s, pos, yaw, 6.0, 50.0)
    ref_pts, ref_kind = candidate_routes(routes, s, pos, yaw, 6.0, 50.0)
    assert np.array_equal(pts[1:], ref_pts[1:]) and np.array_equal(kind[1:], ref_kind[1:])  # the graph paths as before
    assert np.array_equal(pts[0], pts[1]) and (kind[0] != OFF_GRAPH).any()  # row 0: the straightest graph path
    far = kmdw.segments.points[s][0] + np.array([2000.0, 2000.0])
    alone, alone_kind = candidate_routes(off, s, far, 0.3, 60.0, 50.0)  # away from the graph: the heading line stays
    assert np.allclose(alone, alone[:1]) and (alone_kind == OFF_GRAPH).all()


def test_a_slow_agent_gets_the_paths_behind_it_for_a_pushback(kmdw, routes):
    """With ``reverse_routes`` an agent slower than ``reverse_speed_mps`` gets graph paths that start backwards (the
    segment behind it, against its nose), in place of the last forward ones; a faster agent, or without a segment
    behind, the forward paths as before."""
    s, _ = _junction(kmdw)
    seg = kmdw.segments
    pos, yaw = seg.points[s][8], float(seg.heading[s])
    behind = [int(b) for b in np.flatnonzero(np.abs(np.angle(np.exp(1j * (seg.heading - yaw - np.pi)))) < 0.3)
              if point_segment_distance(pos[None], seg.points[b][:-1], seg.points[b][1:]).min() < 1.0]
    assert behind, "the junction's taxiway should be two-way"
    rev = RouteTable(kmdw.segments, dataclasses.replace(CFG, reverse_routes=2))
    fwd_pts, _ = candidate_routes(routes, s, pos, yaw, 1.0, 50.0)
    pts, kind = candidate_routes(rev, s, pos, yaw, 1.0, 50.0, cur_behind=behind[0])
    assert pts.shape == fwd_pts.shape and (pts[:, 0] == 0.0).all()
    backwards = pts[1:, 5, 0] < -20.0  # 50 m along the route, well behind the agent
    assert backwards.any() and not (fwd_pts[1:, 5, 0] < -20.0).any()
    assert len(np.unique(pts[1:][backwards].round(3), axis=0)) <= 2  # at most reverse_routes distinct ones
    n_fwd = int(np.argmax(backwards))  # the forward paths come first, then the ones behind
    assert not backwards[:n_fwd].any() and np.array_equal(pts[1:1 + n_fwd], fwd_pts[1:1 + n_fwd])
    fast, _ = candidate_routes(rev, s, pos, yaw, 5.0, 50.0, cur_behind=behind[0])  # above 3 m/s: no pushback
    assert np.array_equal(fast, candidate_routes(routes, s, pos, yaw, 5.0, 50.0)[0])
    with pytest.raises(DescentInputError, match="routes.reverse_routes"):
        Config.from_dict({"routes": {"num_routes": 4, "reverse_routes": 5}}, source="r.yaml")


def test_faster_agents_branch_further(kmdw, routes):
    lengths = CFG.branch_lengths_m
    assert CFG.branch_speed_floor_mps == 0.0 and routes.bucket(0.0, 50.0) == 0  # by the agent's own speed
    assert lengths[routes.bucket(5.0, 50.0)] == 500.0 and routes.bucket(20.0, 50.0) == len(lengths) - 1
    floored = RouteTable(kmdw.segments, dataclasses.replace(CFG, branch_speed_floor_mps=5.0))
    assert lengths[floored.bucket(0.0, 50.0)] == 500.0  # a standing agent branches as if at 5 m/s: 360 m needed


def test_reachable_turn_needs_room_to_slow_down():
    right = np.pi / 2
    assert reachable_turn(0.0, right, 0.0, 1.5, 1.0)  # standing: any turn
    assert reachable_turn(45.0, 0.0, 0.0, 1.5, 1.0)  # straight on: always
    assert not reachable_turn(45.0, right, 300.0, 1.5, 1.0)  # 45 m/s -> 5 m/s needs ~660 m at 1.5 m/s²
    assert reachable_turn(45.0, right, 700.0, 1.5, 1.0)
    assert reachable_turn(45.0, right, 300.0, 4.0, 1.0)  # a harder brake makes it


def _first_exit_m(kind: np.ndarray, spacing_m: float) -> float:
    """Arc length at which a route first leaves the runway (inf: never)."""
    off = np.flatnonzero((kind != RUNWAY) & (kind != OFF_GRAPH))
    return float(off[0] * spacing_m) if len(off) else float("inf")


def test_a_fast_roll_gets_the_far_exits_instead_of_the_ones_it_passes(kmdw):
    """On KMDW's runways at 45 m/s (a landing roll): without pruning the enumeration budget goes to the first exits
    and the taxiways behind them; with it, no route leaves the runway where the roll cannot slow down for the
    turn, and on some runway the routes reach exits the unpruned set never gets to."""
    base = dict(num_routes=12, num_points=160, branch_lengths_m=[150.0, 300.0, 500.0, 800.0, 1600.0])
    pruned = route_table(kmdw.segments, RouteConfig(**base, reach_brake_mps2=1.5))
    full = route_table(kmdw.segments, RouteConfig(**base, reach_brake_mps2=None))
    seg, speed, gained = kmdw.segments, 45.0, 0
    for s in np.flatnonzero(seg.seg_type == RUNWAY)[::3]:
        pos, yaw = seg.points[s][0], float(seg.heading[s])
        kinds = {}
        for name, table in (("pruned", pruned), ("full", full)):
            pts, kind = candidate_routes(table, int(s), pos, yaw, speed, 50.0)
            kinds[name] = kind[1:]
        exits = [_first_exit_m(k, 10.0) for k in kinds["pruned"]]
        assert min(exits) >= 200.0, f"segment {s}: a route leaves the runway {min(exits)} m ahead at {speed} m/s"
        far = lambda ks: sum(1000.0 <= _first_exit_m(k, 10.0) < float("inf") for k in ks)  # noqa: E731
        gained += far(kinds["pruned"]) > far(kinds["full"])
    assert gained >= 1, "pruning never brought a far exit into the candidate routes"


def _runway_exits(table: RouteTable, seg, speed: float) -> set:
    """Distinct arc lengths (10 m bins) at which the routes of an agent at the start of runway segment ``seg`` leave
    the runway."""
    _, kind = candidate_routes(table, int(seg), table.table.points[seg][0], float(table.table.heading[seg]), speed, 50.0)
    return {_first_exit_m(k, 10.0) for k in kind[1:]} - {float("inf")}


def test_the_branch_cost_lets_the_runway_path_reach_the_far_exits(kmdw):
    """On KMDW's runways at 45 m/s: expanded shortest first (``branch_cost_m: 0``), the paths behind the first exits
    fill the enumeration budget before the runway path gets to the exits further on; charging each branch off the
    straightest successor lets the main line run ahead, so the routes leave the runway at more distinct places, and
    on some runway at places beyond 1000 m that the shortest-first routes never reach."""
    base = dict(num_routes=12, num_points=160, branch_lengths_m=[150.0, 300.0, 500.0, 800.0, 1600.0])
    cheap = route_table(kmdw.segments, RouteConfig(**base, branch_cost_m=0.0))
    costly = route_table(kmdw.segments, RouteConfig(**base, branch_cost_m=300.0))
    more = further = 0
    runways = np.flatnonzero(kmdw.segments.seg_type == RUNWAY)[::3]
    for s in runways:
        a, b = _runway_exits(cheap, s, 45.0), _runway_exits(costly, s, 45.0)
        more += len(b) > len(a)
        further += max(b, default=0.0) >= 1000.0 > max(a, default=0.0)
    assert more >= len(runways) // 4, f"{more} of {len(runways)} runway starts gained exits"
    assert further >= len(runways) // 6, f"{further} of {len(runways)} runway starts reached exits beyond 1000 m"


@pytest.mark.parametrize("field, value", [("reach_band_mps", 0.0), ("reach_brake_mps2", -1.0), ("reach_brake_mps2", float("nan")),
                                          ("branch_speed_floor_mps", -1.0), ("branch_speed_floor_mps", float("inf")),
                                          ("branch_cost_m", -1.0), ("branch_cost_m", float("nan"))])
def test_bad_reachability_settings_name_the_field(field, value):
    with pytest.raises(DescentInputError, match=f"routes.{field}"):
        Config.from_dict({"routes": {field: value}})


def test_route_coverage_tool_on_simulated_data(sim_root_4days, tmp_path):
    """tools/route_coverage.py in a subprocess: the shares are shares and the classes add up to all; in process, with
    only the heading line as a route (no graph within reach), fewer scenes are covered."""
    cfg = tiny_config_dict(sim_root_4days, tmp_path / "run")
    cfg["model"]["decoder"] = "route"
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(cfg))
    tool = Path(__file__).resolve().parents[1] / "tools" / "route_coverage.py"
    proc = subprocess.run([sys.executable, str(tool), "--config", str(path), "--data-root", str(sim_root_4days),
                           "--split", "test", "--json"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    full = json.loads(proc.stdout)
    classes = [g for g in full if g != "all" and not g.startswith("turning on")]
    assert full["all"]["scenes"] == sum(full[c]["scenes"] for c in classes) > 0
    assert all(0.0 <= r["covered"] <= 1.0 for r in full.values())
    line = route_coverage(Config.from_dict({**cfg, "routes": {"max_graph_distance_m": 0.0}}), sim_root_4days, "test")
    assert line["all"]["scenes"] == full["all"]["scenes"]
    assert line["all"]["covered"] < full["all"]["covered"]

"""``descent simulate --keep-separation``: stands beside their taxiway nodes, queues that wait (real KSFO map)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from descent_pyg.core.geometry import point_segment_distance
from descent_pyg.sim.engine import follows_itself
from descent_pyg.sim.errors import AIRCRAFT_SEPARATION_M
from descent_pyg.sim.kinematics import densify
from descent_pyg.sim.params import KEEP_SEPARATION
from descent_pyg.sim.simulate import simulate
from descent_pyg.sim.vehicles import P
from descent_pyg.sim.world import STAND_CLEARANCE_M

ICAO = "KSFO"


@pytest.fixture(scope="module")
def kept(tmp_path_factory):
    root = tmp_path_factory.mktemp("keep")
    return simulate([ICAO], hours=1, days=1, start_date="2023-01-01", seed=5, out_root=root, keep_truth=True,
                    params=KEEP_SEPARATION)


def _lanes(world):
    return cKDTree(np.concatenate([densify(world.xy[[u, v]], 1.0) for u, v in world.graph.edges()]))


def test_stands_keep_clear_of_every_lane_and_each_other(kept):
    world = kept.worlds[ICAO]
    tree = _lanes(world)
    assert len(world.stands) >= 20
    beside = 0
    for n in world.stands.tolist():
        place = world.stand_place(n)
        if len(world.stand_lead_in(n)):
            beside += 1
            assert tree.query(place)[0] >= STAND_CLEARANCE_M - 1e-6
            assert abs(np.linalg.norm(place - world.xy[n]) - KEEP_SEPARATION.stand_offset_m) < 1e-6
        else:  # a dead end parks on its node, clear of every lane but its own edges
            assert world.graph.degree(n) == 1
        for m in world.stands.tolist():
            if m != n:
                d = point_segment_distance(world.stand_place(m)[None], world.xy[n], place)[0]
                assert d >= STAND_CLEARANCE_M - 1e-6, (n, m, d)
    assert beside > len(world.stands) // 2


def test_ground_tracks_leave_the_map_only_on_their_stands_lead_in(kept):
    world = kept.worlds[ICAO]
    tree = _lanes(world)
    leads = [(world.xy[n], world.stand_place(n)) for n in world.stands.tolist() if len(world.stand_lead_in(n))]
    off_total = 0
    taxiing = [P[k] for k in ("parked", "pushback", "taxi", "hold", "taxi_in", "vehicle")]  # not on a runway
    for tr in (tr for day in kept.truth[ICAO] for tr in day):
        pts = tr.xy[tr.on_ground & (tr.t >= 0) & np.isin(tr.phase, taxiing)]
        if not len(pts):
            continue
        off = pts[tree.query(pts)[0] >= 1.5]
        off_total += len(off)
        if len(off):
            d = np.min(np.stack([point_segment_distance(off, a, b) for a, b in leads]), axis=0)
            assert d.max() < 1.5, (tr.track_id, tr.kind, d.max())
    assert off_total > 0  # aircraft did park beside the taxiways


def test_through_traffic_passes_parked_aircraft_beyond_the_minimum(kept):
    """Every aircraft standing at a stand beside its node keeps 45 m from every other ground agent."""
    world = kept.worlds[ICAO]
    places = np.stack([world.stand_place(n) for n in world.stands.tolist() if len(world.stand_lead_in(n))])
    trs = [tr for day in kept.truth[ICAO] for tr in day]
    at = {}  # second -> [(track, xy)] on the ground
    for k, tr in enumerate(trs):
        for t, xy, g in zip(tr.t.tolist(), tr.xy, tr.on_ground):
            if g and t >= 0:
                at.setdefault(t, []).append((k, xy))
    parked_seen = 0
    for t, rows in at.items():
        xy = np.stack([r[1] for r in rows])
        parked = np.flatnonzero(np.min(np.linalg.norm(xy[:, None] - places[None], axis=-1), axis=1) < 0.5)
        parked_seen += len(parked)
        for p in parked.tolist():
            d = np.linalg.norm(xy - xy[p], axis=1)
            d[p] = np.inf
            assert d.min() >= AIRCRAFT_SEPARATION_M, (t, rows[p][0], d.min())
    assert parked_seen > 100


def test_follows_itself_only_in_a_cycle():
    assert follows_itself({1: 2, 2: 3, 3: 1}, 1)
    assert follows_itself({1: 2, 2: 1}, 2)
    assert not follows_itself({1: 2, 2: 3}, 1)  # a queue behind its head (3 follows nobody)
    assert not follows_itself({1: 2, 2: 3, 3: 2}, 1)  # 1 queues behind a deadlock it is not part of
    assert not follows_itself({}, 1)

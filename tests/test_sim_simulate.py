"""End-to-end simulator tests on the real shipped maps (one hour at KMDW and KBOS, written to disk)."""

from __future__ import annotations

import csv
import re

import numpy as np
import pytest
from scipy.spatial import cKDTree

from descent_pyg.core.airports import get_airport
from descent_pyg.core.limits import LIMIT_COLUMNS, REQUIRED_KEYS, limits_path, read_limits
from descent_pyg.core.geometry import point_segment_distance
from descent_pyg.sim.kinematics import densify
from descent_pyg.sim.simulate import simulate
from descent_pyg.sim.vehicles import P
from descent_pyg.sim.writer import CSV_COLUMNS, graph_path

AIRPORTS = ("KMDW", "KBOS")
MAX_ACCEL, MAX_BRAKE = 2.4, 3.0
EDGE_MOVEMENTS = 4


@pytest.fixture(scope="session")
def sim_root(tmp_path_factory):
    root = tmp_path_factory.mktemp("simroot")
    report = simulate(list(AIRPORTS), hours=1, days=1, start_date="2023-01-01", seed=5, out_root=root, keep_truth=True)
    return root, report


def _rows(path):
    with open(path, newline="") as fh:
        rd = csv.reader(fh)
        header = next(rd)
        return header, list(rd)


def test_layout_and_csv_format(sim_root):
    root, report = sim_root
    for icao in AIRPORTS:
        ap = get_airport(icao)
        (path,) = report.files[icao]
        assert re.fullmatch(rf"{icao}_1_1672574400\.csv", path.name) and path.parent == root / "raw_trajectories" / icao.lower()
        header, rows = _rows(path)
        assert tuple(header) == CSV_COLUMNS
        assert len(rows) == report.rows[icao][0] > 1000
        num = np.array([[float(v) for i, v in enumerate(r) if i != 10] for r in rows])
        frame, ids, alt, spd, hdg, lat, lon, rng_km, brg, typ, x, y = num.T
        assert frame.min() == 0 and frame.max() <= 3599 and np.all(frame == np.round(frame)) and np.all(ids == np.round(ids))
        assert {r[10] for r in rows} == {"[ORG]", "[INT]"}
        assert set(np.unique(typ)) <= {0.0, 1.0, 2.0} and 0.0 in typ and 1.0 in typ
        assert (alt < ap.max_alt_ft).all() and (spd >= 0).all() and (hdg >= 0).all() and (hdg < 360).all()
        assert (np.abs(brg) <= np.pi + 1e-9).all()
        assert np.allclose(x, rng_km * np.cos(brg), atol=2e-6) and np.allclose(y, rng_km * np.sin(brg), atol=2e-6)
        assert ap.inside_fence(lat, lon).all()
        # x north / y east against an independent geodesic (geographiclib), within 1 m
        from geographiclib.geodesic import Geodesic

        for k in np.linspace(0, len(rows) - 1, 25).astype(int):
            g = Geodesic.WGS84.Inverse(ap.ref_lat, ap.ref_lon, lat[k], lon[k])
            b = np.radians(g["azi1"])
            assert abs(g["s12"] * np.cos(b) - x[k] * 1000) < 1.0 and abs(g["s12"] * np.sin(b) - y[k] * 1000) < 1.0


def test_limits_and_graph_written(sim_root):
    root, report = sim_root
    from descent_pyg.maps.amelia_pkl import read_semantic_graph

    for icao in AIRPORTS:
        lim = read_limits(limits_path(root, icao))
        assert set(REQUIRED_KEYS) <= set(lim) and set(lim["limits"]) == set(LIMIT_COLUMNS)
        _, rows = _rows(report.files[icao][0])
        alt = np.array([float(r[2]) for r in rows])
        assert lim["limits"]["Altitude"]["max"] == pytest.approx(alt.max()) and lim["espg_4326"]["north"] > lim["espg_4326"]["south"]
        g = read_semantic_graph(graph_path(root, icao))
        assert g["map_infos"]["all_polylines"].shape[1] == 10 and g["hold_lines"].shape[1] == 6


def test_read_back_by_project_readers(sim_root):
    root, report = sim_root
    from descent_pyg.data.amelia_csv import read_track_file
    from descent_pyg.maps.airfield import load_airfield

    for icao in AIRPORTS:
        af = load_airfield(icao, data_root=root)
        assert len(af.node_xy) > 100
        tf = read_track_file(report.files[icao][0])
        _, rows = _rows(report.files[icao][0])
        assert tf.num_rows == report.rows[icao][0] and sum(tf.dropped.values()) == 0
        assert tf.num_frames == len({r[0] for r in rows}) <= 3600  # seconds with no agent leave Frame gaps, as in Amelia


def _truth(report, icao):
    return [tr for day in report.truth[icao] for tr in day]


def test_kinematic_limits_on_truth(sim_root):
    _, report = sim_root
    for icao in AIRPORTS:
        trs = _truth(report, icao)
        assert max(tr.speed.max() for tr in trs) <= 95.0
        acc = np.concatenate([np.diff(tr.speed)[np.diff(tr.t) == 1] for tr in trs])
        assert acc.max() <= MAX_ACCEL + 1e-6 and acc.min() >= -MAX_BRAKE - 1e-6
        deps = [tr for tr in trs if tr.kind == "departure" and (tr.phase == P["takeoff"]).any()]
        assert deps and max(tr.speed[tr.phase == P["takeoff"]].max() for tr in deps) >= 70.0
        climb = [np.diff(tr.alt_m)[(tr.phase[1:] == P["climb"]) & (np.diff(tr.alt_m) > 0)] for tr in deps]
        vz = np.concatenate(climb)
        assert len(vz) and 8.0 - 1e-6 <= vz.min() and vz.max() <= 12.0 + 1e-6


def test_ground_agents_on_segments(sim_root):
    _, report = sim_root
    for icao in AIRPORTS:
        world = report.worlds[icao]
        pts = np.concatenate([densify(world.xy[[u, v]], 1.0) for u, v in world.graph.edges()])
        tree = cKDTree(pts)
        for tr in _truth(report, icao):
            sel = tr.on_ground & (tr.t >= 0)
            if sel.any():
                d, _ = tree.query(tr.xy[sel])
                assert d.max() < 1.5, (tr.track_id, tr.kind, d.max())


def _lock_intervals(tr):
    """Per-runway ownership intervals ``(t0, t1, {runway})`` from acquire/release events (releases may be partial)."""
    out, open_ = [], {}
    for ev in tr.events:
        for r in ev[3]:
            if ev[1] == "acquire":
                open_[r] = ev[0]
            elif ev[1] == "release" and r in open_:
                out.append((open_.pop(r), ev[0], {r}))
    out.extend((t0, np.inf, {r}) for r, t0 in open_.items())
    return out


def test_one_aircraft_per_runway_and_hold_short(sim_root):
    _, report = sim_root
    for icao in AIRPORTS:
        world = report.worlds[icao]
        occupancy = {}
        for tr in _truth(report, icao):
            lab = np.zeros((len(tr.t), len(world.runways)), dtype=bool)
            for rw in world.runways:
                pv = rw.paved_xy()
                lab[:, rw.index] = (point_segment_distance(tr.xy, pv[0], pv[1]) < world.params.runway_half_width_m) & tr.on_ground
            locks = _lock_intervals(tr)
            for k, r in zip(*np.nonzero(lab)):
                t = tr.t[k]
                occupancy.setdefault((r, t), []).append(tr.track_id)
                assert any(a <= t <= b and r in g for a, b, g in locks), (icao, tr.track_id, tr.kind, t, r)
        worst = max(len(v) for v in occupancy.values())
        assert worst == 1, (icao, worst)
        holds = [tr for tr in _truth(report, icao) if (tr.phase == P["hold"]).any()]
        assert holds and all(np.all(tr.speed[tr.phase == P["hold"]] == 0.0) for tr in holds)


def test_same_seed_byte_identical(sim_root, tmp_path):
    root, report = sim_root
    again = simulate(["KMDW"], hours=1, days=1, start_date="2023-01-01", seed=5, out_root=tmp_path, write_graph=False)
    assert again.files["KMDW"][0].read_bytes() == report.files["KMDW"][0].read_bytes()
    assert limits_path(tmp_path, "KMDW").read_bytes() == limits_path(root, "KMDW").read_bytes()
    other = simulate(["KMDW"], hours=1, days=1, start_date="2023-01-01", seed=6, out_root=tmp_path / "b", write_graph=False)
    assert other.files["KMDW"][0].read_bytes() != report.files["KMDW"][0].read_bytes()


def test_departures_not_starved(sim_root):
    _, report = sim_root
    for icao in AIRPORTS:
        c = report.counts[icao]
        # demand of the hour vs movements in it: a few are still taxiing/approaching at the hour's end
        assert c["takeoffs"] >= c["departure_demand"] - EDGE_MOVEMENTS and c["landings"] >= c["arrival_demand"] - EDGE_MOVEMENTS, (icao, c)
        holds = [int((tr.phase == P["hold"]).sum()) for tr in _truth(report, icao) if tr.kind == "departure"]
        assert max(holds) < 900, (icao, max(holds))  # no departure holds short for 15 min


def test_calibration_of_written_hour(sim_root, tmp_path):
    from descent_pyg.sim.calibration import calibrate

    _, report = sim_root
    stats = calibrate(report, tmp_path)
    for icao in AIRPORTS:
        s = stats[icao]
        assert 50.0 < s["path50_mean_m"] < s["path50_moving_mean_m"] and 0.0 < s["stationary_share"] < 1.0
        assert s["per_hour"]["takeoffs"] == report.counts[icao]["takeoffs"] and s["top_speed_mps"] <= 95.0
        png = tmp_path / f"sim_{icao.lower()}.png"
        assert png.read_bytes()[:4] == b"\x89PNG" and png.stat().st_size < 300_000

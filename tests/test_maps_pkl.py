"""Amelia semantic_graph.pkl: writer/reader agreement with the shipped OSM maps, restricted unpickling."""

import pickle
from pathlib import Path

import numpy as np
import pytest

from descent_pyg.core.airports import get_airport
from descent_pyg.core.config import MapConfig
from descent_pyg.core.errors import DescentInputError
from descent_pyg.core.limits import write_limits
from descent_pyg.maps.airfield import load_airfield
from descent_pyg.maps.amelia_pkl import read_semantic_graph, write_semantic_graph_for_airport
from descent_pyg.maps.osm import read_osm, shipped_map_path


def make_root(root: Path, icao: str) -> Path:
    ap = get_airport(icao)
    write_semantic_graph_for_airport(icao, root / "graph_data_a10v01os" / icao.lower() / "semantic_graph.pkl")
    box = {"north": 0.0, "east": 0.0, "south": 0.0, "west": 0.0}
    stats = {"min": 0.0, "max": 3000.0, "mean": 100.0, "std": 10.0}
    write_limits(root / "assets" / icao.lower() / "limits.json", {
        "airport_name": icao, "airport_id": icao, "ref_lat": ap.ref_lat, "ref_lon": ap.ref_lon, "range_scale": 1000.0,
        "ll_offset": 0.002, "espg_4326": box, "espg_3857": box, "limits": {"Altitude": stats}})
    return root


@pytest.mark.parametrize("icao", ["KMSY", "KSFO"])
def test_pkl_and_osm_readers_agree(tmp_path, icao):
    root = make_root(tmp_path, icao)
    from_osm = load_airfield(icao, use_cache=False)
    from_pkl = load_airfield(icao, data_root=root, use_cache=False)
    a, b = from_osm.segments, from_pkl.segments
    for name in ("seg_type", "runway_id", "start_node", "end_node", "reverse", "succ"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    for name in ("points", "center", "heading", "length"):
        assert np.allclose(getattr(a, name), getattr(b, name), atol=1e-6), name
    assert np.allclose(from_osm.node_xy, from_pkl.node_xy, atol=1e-6)
    assert [r.name for r in from_osm.runways] == [r.name for r in from_pkl.runways]
    assert np.allclose(from_osm.sdf.grid, from_pkl.sdf.grid, atol=1e-4)
    assert from_pkl.source.endswith("semantic_graph.pkl")


def test_pkl_structure(tmp_path):
    root = make_root(tmp_path, "KMSY")
    obj = read_semantic_graph(root / "graph_data_a10v01os" / "kmsy" / "semantic_graph.pkl")
    raw = read_osm(shipped_map_path("KMSY"))
    poly = obj["map_infos"]["all_polylines"]
    assert poly.dtype == np.float32 and poly.shape == (2 * len(raw.edges), 10)
    assert set(np.unique(poly[:, 8])) <= {1.0, 3.0, 4.0}
    assert obj["hold_lines"].shape[1] == 6 and (obj["hold_lines"][:, 4] == 1).all()
    g = obj["graph_networkx"]
    assert g.is_directed() and g.number_of_nodes() == len(raw.osm_id)
    node = next(iter(g.nodes(data=True)))[1]
    assert set(node) == {"x", "y", "node_type"} and -91 < node["x"] < -89  # x = lon at KMSY
    n_rows = sum(len(obj["map_infos"][k]) for k in ("hold_line", "exit", "thr_id", "taxiway", "ramp"))
    assert n_rows == len(poly)


def test_forbidden_class_rejected(tmp_path):
    bad = tmp_path / "graph_data_a10v01os" / "kmsy" / "semantic_graph.pkl"
    bad.parent.mkdir(parents=True)
    bad.write_bytes(pickle.dumps({"map_infos": {}, "graph_networkx": Path("/etc/passwd")}))
    with pytest.raises(DescentInputError, match="semantic_graph.pkl.*forbidden"):
        read_semantic_graph(bad)


def test_missing_limits_and_graph(tmp_path):
    with pytest.raises(DescentInputError, match="semantic_graph"):
        load_airfield("KMSY", data_root=tmp_path, use_cache=False)
    write_semantic_graph_for_airport("KMSY", tmp_path / "graph_data_x" / "kmsy" / "semantic_graph.pkl")
    with pytest.raises(DescentInputError, match="limits.json"):
        load_airfield("KMSY", data_root=tmp_path, cfg=MapConfig(), use_cache=False)

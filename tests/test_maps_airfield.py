"""Airfield build on all ten real maps: connectivity, caps, successors, runways, crossings, SDF, PyG."""

import numpy as np
import pytest
import torch
from scipy.sparse.csgraph import connected_components
from scipy.sparse import coo_matrix
from torch_geometric.data import Batch

from descent_pyg.core import keys
from descent_pyg.core.airports import AIRPORTS
from descent_pyg.core.config import MapConfig
from descent_pyg.data.heterograph import airfield_to_pyg
from descent_pyg.losses.sdf import raster_lookup
from descent_pyg.maps.airfield import load_airfield

# Runway lines present in each shipped map, counted on `descent maps render` plots (one red line per
# physical runway) and by clustering the node-type-3 edges by axis. Real airports (FAA/AIP):
# KBOS 6 (4L/22R, 4R/22L, 9/27, 14/32, 15L/33R, 15R/33L); KDCA 3; KEWR 3; KJFK 4; KLAX 4; KMSY 2;
# KSEA 3; KSFO 4; KMDW 5 in reality, 4 in the map (one of the 13/31 parallels is missing);
# PANC 3 in reality (7L/25R, 7R/25L, 15/33), 4 in the map: it also holds Lake Hood's strip (~155° true).
EXPECTED_RUNWAYS = {"KBOS": 6, "KDCA": 3, "KEWR": 3, "KJFK": 4, "KLAX": 4, "KMDW": 4, "KMSY": 2, "KSEA": 3,
                    "KSFO": 4, "PANC": 4}


@pytest.fixture(scope="session")
def cache_cfg(tmp_path_factory):
    return MapConfig(cache_dir=str(tmp_path_factory.mktemp("map_cache")))


@pytest.fixture(scope="session")
def fields(cache_cfg):
    return {icao: load_airfield(icao, cfg=cache_cfg) for icao in AIRPORTS}


@pytest.mark.parametrize("icao", AIRPORTS)
def test_connected_caps_successors(fields, icao):
    f = fields[icao]
    s = f.segments
    n = len(f.node_xy)
    edges = np.asarray(list(f.graph.edges()))
    assert f.graph.number_of_nodes() == n
    adj = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
    assert connected_components(adj, directed=False)[0] == 1
    cap = np.where(s.seg_type == keys.RUNWAY, f.cfg.max_len_runway_m, f.cfg.max_len_other_m)
    assert (s.length <= cap + 0.01).all()
    arc = np.linalg.norm(np.diff(s.points, axis=1), axis=2).sum(1)
    # the 20 resampled points cut corners, so their chord length is at most the arc length
    assert (arc <= s.length + 1e-6).all() and np.median(arc / s.length) > 0.999
    a, b = s.succ
    assert len(a) > len(s)
    assert np.linalg.norm(s.points[b, 0] - s.points[a, -1], axis=1).max() < 0.5
    assert (b != s.reverse[a]).all()
    assert (s.reverse[s.reverse] == np.arange(len(s))).all()
    assert np.allclose(s.points[s.reverse], s.points[:, ::-1])
    assert set(np.unique(s.seg_type)) == {keys.TAXIWAY, keys.RUNWAY, keys.HOLD_LINE}
    assert ((s.runway_id >= 0) == (s.seg_type == keys.RUNWAY)).all()


@pytest.mark.parametrize("icao", AIRPORTS)
def test_runways_are_straight_lines(fields, icao):
    f = fields[icao]
    assert len(f.runways) == EXPECTED_RUNWAYS[icao]
    for r in f.runways:
        d = (r.end_b - r.end_a) / np.linalg.norm(r.end_b - r.end_a)
        rel = f.node_xy[r.node_path] - r.end_a
        assert np.abs(rel[:, 0] * d[1] - rel[:, 1] * d[0]).max() < 5.0, r.name
        assert np.all(np.diff(rel @ d) > 0), r.name  # ordered from end_a to end_b, no fold-back
        pts = f.segments.points[r.segments_ab].reshape(-1, 2) - r.end_a
        assert np.abs(pts[:, 0] * d[1] - pts[:, 1] * d[0]).max() < 5.0
        assert abs(np.cos(r.heading_ab - np.arctan2(d[1], d[0])) - 1) < 1e-6
        assert len(r.segments_ab) == len(r.segments_ba) > 0
        # 1609 m extension at both ends plus the pavement (PANC's Lake Hood strip, the shortest, ~650 m)
        assert np.linalg.norm(r.end_b - r.end_a) > 3218 + 600


def test_ghost_runways_collapsed(fields):
    # SOURCE.md: KEWR had 54.7 km of runway edges for 3 runways; one line each leaves < 25 km.
    for icao in ("KEWR", "KMSY", "KDCA"):
        f = fields[icao]
        assert f.repairs["runway_fold_backs"] > 0
        fwd = f.segments.seg_type[0::2] == keys.RUNWAY
        total = f.segments.length[0::2][fwd].sum()
        lines = sum(np.linalg.norm(r.end_b - r.end_a) for r in f.runways)
        assert total == pytest.approx(lines, rel=1e-6)
    assert fields["KEWR"].repairs["runway_overlap_removed_m"] > 25000


def test_ksfo_crossings_joined(fields):
    f = fields["KSFO"]
    s = f.segments
    assert f.repairs["junction_runway_taxiway"] >= 17
    a, b = s.succ
    turn = (s.seg_type[a] != keys.RUNWAY) & (s.seg_type[b] == keys.RUNWAY)
    turn_nodes = set(s.end_node[a[turn]].tolist())
    joined = 0
    for p in f.junction_xy:
        node = int(np.argmin(np.linalg.norm(f.node_xy - p, axis=1)))
        if np.linalg.norm(f.node_xy[node] - p) < 0.01 and node in turn_nodes:
            joined += 1
    assert joined >= 17


def test_sdf_lookup(fields):
    f = fields["KBOS"]
    centres = torch.tensor(f.segments.center, dtype=torch.float64, requires_grad=True)
    d = raster_lookup(f.sdf, centres)
    # on the centreline: bilinear over 5 m cells whose corners are up to a half diagonal away
    assert d.median().item() < 2.0 and d.max().item() < 1.5 * f.sdf.resolution
    off = centres + torch.tensor([40.0, 0.0], dtype=torch.float64)
    d_off = raster_lookup(f.sdf, off)
    assert d_off.max().item() <= 45.0 and d_off.mean().item() > d.mean().item()
    d_off.sum().backward()
    assert torch.isfinite(centres.grad).all() and centres.grad.abs().sum() > 0
    assert f.sdf.resolution == 5.0


def test_pyg_batch_offsets(fields):
    a, b = airfield_to_pyg(fields["KMSY"]), airfield_to_pyg(fields["KDCA"])
    batch = Batch.from_data_list([a, b])
    n_a = a[keys.SEGMENT].num_nodes
    ei = batch[keys.SUCC].edge_index
    e_a = a[keys.SUCC].edge_index.shape[1]
    assert torch.equal(ei[:, :e_a], a[keys.SUCC].edge_index)
    assert torch.equal(ei[:, e_a:], b[keys.SUCC].edge_index + n_a)
    assert batch[keys.SEGMENT].points.shape == (n_a + b[keys.SEGMENT].num_nodes, 20, 2)
    assert batch[keys.SEGMENT].points.dtype == torch.float32


def test_cache_roundtrip_and_invalidation(fields, cache_cfg):
    f = fields["KMSY"]
    again = load_airfield("KMSY", cfg=cache_cfg)
    assert again.cached
    for name in ("points", "succ", "seg_type", "runway_id", "reverse"):
        assert np.array_equal(getattr(again.segments, name), getattr(f.segments, name))
    assert [r.name for r in again.runways] == [r.name for r in f.runways]
    assert again.repairs == f.repairs
    assert again.graph.number_of_edges() == f.graph.number_of_edges()
    other = MapConfig(cache_dir=cache_cfg.cache_dir, max_len_other_m=20.0)
    rebuilt = load_airfield("KMSY", cfg=other)
    assert not rebuilt.cached and rebuilt.segments.length[rebuilt.segments.seg_type == keys.TAXIWAY].max() <= 20.01

"""Scene edge cases handled per the Amelia protocol (docs/format.md §3), on tiny hand-made KMDW files.

Cases: an airborne agent 30 km off the map, a file shorter than one window, a single agent, one agent
left after the "first and last frame" rule, 41 agents, 40 agents plus a short-lived 41st, all
stationary, stationary but one moving row, futures interpolated (``[INT]``) or missing, and the
2-``[ORG]``-points validity threshold.
Windows are L = 60 unique frames, so a file of T frames has T - 59 windows (hand counts below).
For the accepted scenes the real dataset, sampler and a tiny model are run end to end.
"""

from __future__ import annotations

from pathlib import Path
from typing import Dict, List, Optional, Sequence

import numpy as np
import pytest
import torch
from torch_geometric.data import Batch

from descent_pyg.core import keys as K
from descent_pyg.core.airports import get_airport
from descent_pyg.core.config import Config, MapConfig, SamplerConfig, SceneConfig
from descent_pyg.core.geodesy import AirportFrame
from descent_pyg.data.amelia_csv import read_track_file
from descent_pyg.data.dataset import SPLITS, AmeliaSceneDataset, build_item
from descent_pyg.data.focal import STRATEGIES, select_focal
from descent_pyg.data.scene_index import SceneIndex
from descent_pyg.maps.airfield import load_airfield
from descent_pyg.sampling.samplers import build_sampler
from descent_pyg.sim.writer import LimitsAccumulator, csv_path, write_graph
from descent_pyg.training.run import build_model
from tests.test_data_fixtures import HEADER

ICAO = "KMDW"
UNIX0 = 1685620800
H, F = K.HIST_LEN, K.FUT_LEN
MPS_PER_KT = K.KNOTS_TO_MPS
FAR_KM = 30.0
FAR_ALT_FT = 3000.0
RULES = ("still", "no_aircraft", "agent_count", "no_valid_agent", "too_few_kept")
# file -> (accepted window starts, rejected windows by rule) — hand counts from docs/format.md §3
EXPECTED = {
    "far": ([0, 1, 2], {}),
    "short": ([], {}),  # 59 frames: no window at all
    "single": ([], {"agent_count": 3, "too_few_kept": 3}),
    "one_kept": ([], {"too_few_kept": 3}),
    "crowd41": ([], {"agent_count": 1}),
    "crowd40": ([5], {"agent_count": 5}),
    "still": ([], {"still": 2}),
    "almost_still": ([1], {"still": 1}),
    "interp": ([0, 1], {}),
    "all_int": ([], {"no_valid_agent": 1}),
    "threshold": ([0], {}),
}
INTERP_INT_FRAMES = (15, 16, 30, 45, 59, 60)  # [INT] rows of agent 1 in "interp"


def _agent(aid: int, frames: Sequence[int], xy_km: Sequence[float], vel_km: Sequence[float] = (0.005, 0.0),
           alt_ft: float = 0.0, typ: int = 0, int_frames: Sequence[int] = (), speed_kt: Optional[float] = None) -> Dict:
    """Columns of one agent moving at ``vel_km`` km per frame (1 s) from ``xy_km`` (x north, y east)."""
    f = np.asarray(frames, dtype=np.int64)
    x, y = xy_km[0] + vel_km[0] * f, xy_km[1] + vel_km[1] * f
    kt = np.hypot(*vel_km) * 1000.0 / MPS_PER_KT if speed_kt is None else speed_kt
    return {"Frame": f, "ID": np.full(f.size, aid), "Altitude": np.full(f.size, alt_ft), "Speed": np.full(f.size, kt),
            "Heading": np.full(f.size, np.degrees(np.arctan2(vel_km[1], vel_km[0])) % 360.0),
            "Type": np.full(f.size, float(typ)), "org": ~np.isin(f, int_frames), "x": x, "y": y}


def _cases(centres_km: np.ndarray) -> Dict[str, List[Dict]]:
    """Agents of every case; ``centres_km`` are taxiway segment centres (km) to start on-map agents at."""
    c = centres_km
    r62, r60 = range(62), range(60)
    still = [_agent(i + 1, range(61), c[i], vel_km=(0.0, 0.0)) for i in range(3)]
    almost = [_agent(i + 1, range(61), c[i], vel_km=(0.0, 0.0)) for i in range(2)]
    almost[0]["Speed"][60] = 5.0  # the only non-zero Speed of the file, in window 1 only
    thr = [_agent(1, r60, c[0], int_frames=[f for f in range(H, 60) if f not in (H, H + 19)]),
           _agent(2, r60, c[1], int_frames=[f for f in range(H, 60) if f not in (H, H + 20)])]
    return {
        "far": [_agent(1, r62, c[0]), _agent(2, r62, (FAR_KM, 0.0), vel_km=(0.1, 0.0), alt_ft=FAR_ALT_FT)],
        "single": [_agent(1, r62, c[0])],
        "short": [_agent(i + 1, range(59), c[i]) for i in range(2)],
        "one_kept": [_agent(1, r62, c[0]), _agent(2, range(31), c[1])],
        "crowd41": [_agent(i + 1, r60, c[i]) for i in range(41)],
        "crowd40": [_agent(i + 1, range(65), c[i]) for i in range(40)] + [_agent(41, range(5), c[40])],
        "still": still,
        "almost_still": almost,
        "interp": [_agent(1, range(61), c[0], int_frames=INTERP_INT_FRAMES),
                   _agent(2, range(61), c[1], int_frames=range(H, 61)),
                   _agent(3, [*range(21), 60], c[2]),   # future missing, back at frame 60: valid in window 1
                   _agent(4, [*range(11), 60], c[3])],  # only one [ORG] future point in window 1: invalid
        "all_int": [_agent(i + 1, r60, c[i], int_frames=range(H, 60)) for i in range(2)],
        "threshold": thr,  # agent 1: 2 [ORG] points in the first 20 future steps (valid); agent 2: 1 (invalid)
    }


def _write(path: Path, agents: List[Dict], frame: AirportFrame, acc: LimitsAccumulator) -> Path:
    cols = {k: np.concatenate([a[k] for a in agents]) for k in agents[0]}
    order = np.lexsort((cols["ID"], cols["Frame"]))
    cols = {k: v[order] for k, v in cols.items()}
    lat, lon = frame.xy_km_to_latlon(cols["x"], cols["y"])
    rng_km, brg = frame.range_bearing(lat, lon)
    cols.update(Lat=lat, Lon=lon, Range=rng_km, Bearing=brg)
    acc.add({"t": cols["Frame"], **cols})
    lines = [HEADER] + [
        f"{fr},{i},{al:.2f},{sp:.4f},{hd:.4f},{la:.8f},{lo:.8f},{rg:.6f},{br:.6f},{ty:.1f},"
        f"{'[ORG]' if o else '[INT]'},{x:.6f},{y:.6f}"
        for fr, i, al, sp, hd, la, lo, rg, br, ty, o, x, y in zip(*(cols[k] for k in (
            "Frame", "ID", "Altitude", "Speed", "Heading", "Lat", "Lon", "Range", "Bearing", "Type", "org", "x", "y")))]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture(scope="module")
def root(tmp_path_factory) -> Dict:
    """Amelia-layout root (CSVs, ``assets/kmdw/limits.json``, ``graph_data_a10v01os``) with one file per case."""
    base = tmp_path_factory.mktemp("edge_scenes")
    map_cfg = MapConfig(cache_dir=str(base / "map_cache"))
    shipped = load_airfield(ICAO, cfg=map_cfg)
    seg = shipped.segments
    centres = np.unique(np.round(seg.center[seg.seg_type == K.TAXIWAY] / 1000.0, 2), axis=0)
    centres = centres[np.linspace(0, len(centres) - 1, 41).astype(int)]
    airport = get_airport(ICAO)
    frame, acc = AirportFrame(airport.ref_lat, airport.ref_lon), LimitsAccumulator()
    paths = {name: _write(csv_path(base, ICAO, 1, UNIX0 + 3600 * k), agents, frame, acc)
             for k, (name, agents) in enumerate(_cases(centres).items())}
    acc.write(base, airport)
    write_graph(base, ICAO)
    af = load_airfield(ICAO, data_root=base, cfg=map_cfg)
    return {"base": base, "paths": paths, "map_cfg": map_cfg, "af": af}


@pytest.fixture(scope="module")
def indexes(root) -> Dict[str, SceneIndex]:
    from descent_pyg.data.amelia_csv import airport_limits

    limits = airport_limits(root["base"], ICAO)
    hold_km = root["af"].hold_line_xy / 1000.0
    return {name: SceneIndex.build([read_track_file(p, limits)], SceneConfig(), hold_km)
            for name, p in root["paths"].items()}


def _cfg(root, **data) -> Config:
    return Config.from_dict({
        "data": {"data_root": str(root["base"]), "airports": [ICAO], "split_type": "random", **data},
        "maps": {"cache_dir": root["map_cfg"].cache_dir},
        "model": {"hidden_dim": 16, "num_heads": 2, "motion_layers": 1, "scene_layers": 1, "decoder_depth": 1},
    })


@pytest.fixture(scope="module")
def datasets(root) -> Dict[str, AmeliaSceneDataset]:
    cfg = _cfg(root)
    return {split: AmeliaSceneDataset(cfg, split) for split in SPLITS}


@pytest.mark.parametrize("name", list(EXPECTED))
def test_index_accepts_exactly_the_protocol_windows(indexes, name):
    index = indexes[name]
    starts, reject = EXPECTED[name]
    assert index.scene_start.tolist() == starts
    assert set(index.stats["reject"]) <= set(RULES)
    assert {rule: n for rule, n in index.stats["reject"].items() if n} == reject
    assert index.stats["blacklist"] == ([] if starts else [index.paths[0].stem])
    assert np.all((index.num_agents >= 2) & (index.num_agents <= 40))
    assert len(index) == len(starts)
    for i in range(len(index)):
        assert index.agent_valid[index.ptr[i]:index.ptr[i + 1]].any()


def test_kept_and_valid_agents_per_rule(indexes):
    def agents(name, i):
        sc = indexes[name].scene(i)
        return sc.agent_ids.tolist(), sc.valid.tolist()

    assert [agents("far", i) for i in range(3)] == [([1, 2], [True, True])] * 3
    assert agents("crowd40", 0) == (list(range(1, 41)), [True] * 40)  # the 41st counted, then gone
    assert agents("almost_still", 0) == ([1, 2], [True, True])
    assert agents("interp", 0) == ([1, 2], [True, False])  # 3, 4 absent at the last frame
    assert agents("interp", 1) == ([1, 2, 3, 4], [True, False, True, False])
    assert agents("threshold", 0) == ([1, 2], [True, False])
    far = indexes["far"].scene(0)
    assert far.seq[1, H - 1, K.SEQ_X] == pytest.approx(FAR_KM + 0.1 * (H - 1), abs=1e-5)
    assert far.seq[1, 0, K.SEQ_Z] == pytest.approx(1.0) and np.isfinite(far.seq).all()  # limits: 0..3000 ft
    gap = indexes["interp"].scene(1)  # agent 3 (row 2) missing at frames 21..59: filled, flagged False
    assert np.isfinite(gap.seq).all() and not gap.mask[2, 20:59].any() and gap.mask[2, [19, 59]].all()


def test_focal_is_never_an_agent_without_org_future(indexes):
    for index in indexes.values():
        for i in range(len(index)):
            sc = index.scene(i)
            fut_org = sc.mask[:, H:].sum(1)
            for strategy in STRATEGIES:
                for seed in range(20):
                    f = select_focal(sc, strategy, np.random.default_rng(seed))
                    assert sc.valid[f] and fut_org[f] >= 2
    sc = indexes["threshold"].scene(0)
    sc.valid[:] = False
    with pytest.raises(ValueError):
        select_focal(sc, "random", np.random.default_rng(0))


def _check_item(d, scene) -> None:
    a, s = d[K.AGENT], d[K.SEGMENT]
    n = scene.num_agents
    assert int(a.num_nodes) == n and int(a.focal.sum()) == 1 and int(s.num_nodes) > 0
    for store in (a, s):
        for key, value in store.items():
            if torch.is_tensor(value) and value.is_floating_point():
                assert torch.isfinite(value).all(), key
    for et in K.EDGE_TYPES:
        assert torch.isfinite(d[et].edge_attr).all()
    f = int(a.focal.nonzero()[0, 0])
    assert torch.equal(a.fut_mask[f], torch.from_numpy(scene.mask[f, H:]))
    assert int(a.fut_mask[f].sum()) >= 2 and bool(scene.valid[f])
    assert int(((d[K.SEG_TO_AGENT].edge_index[1] == f)).sum()) == int(s.num_nodes)


def test_dataset_items_over_all_splits(datasets, indexes):
    accepted = sum(len(v[0]) for v in EXPECTED.values())
    assert sum(len(ds) for ds in datasets.values()) == accepted
    seen = set()
    for ds in datasets.values():
        for i in range(len(ds)):
            part, j = ds.locate(i)
            sid = int(part.scenes[j])
            seen.add(sid)
            _check_item(ds[i], part.index.scene(sid))
    assert len(seen) == accepted


def _scene_id(part, stem: str, start: int) -> int:
    stems = np.array([p.stem for p in part.index.paths])
    hit = np.flatnonzero((stems[part.index.scene_file] == stem) & (part.index.scene_start == start))
    assert hit.size == 1
    return int(hit[0])


def test_interpolated_and_missing_futures_are_masked(root, datasets):
    part, cfg = datasets["train"].parts[0], _cfg(root)
    stem = root["paths"]["interp"].stem
    d = build_item(part, _scene_id(part, stem, 0), 0, cfg)
    want = ~np.isin(np.arange(H, H + F), INTERP_INT_FRAMES)
    assert d[K.AGENT].fut_mask[0].tolist() == want.tolist()
    sid1 = _scene_id(part, stem, 1)
    d = build_item(part, sid1, 2, cfg)  # agent 3: rows at frames 1..20 and 60 only
    want = np.isin(np.arange(1 + H, 61), [*range(21), 60])
    assert d[K.AGENT].fut_mask[2].tolist() == want.tolist()
    _check_item(d, part.index.scene(sid1))


def test_far_agent_gets_nearest_segments(root, datasets):
    part, cfg = datasets["train"].parts[0], _cfg(root)
    sid = _scene_id(part, root["paths"]["far"].stem, 0)
    d = build_item(part, sid, 1, cfg)
    _check_item(d, part.index.scene(sid))
    radius_cfg = SamplerConfig(name="radius")
    d = build_item(part, sid, 1, cfg, sampler=build_sampler(root["af"], radius_cfg))  # nothing within 300 m
    pos = d[K.AGENT].pos[1].double().numpy()
    assert int(d[K.SEGMENT].num_nodes) == radius_cfg.topk
    gid = d[K.SEGMENT].global_id.numpy()
    dist = np.linalg.norm(root["af"].segments.center - pos, axis=1)
    assert dist[gid].min() > 20_000 and dist[gid].min() == pytest.approx(dist.min())


def test_model_forward_is_finite_on_every_edge_scene(root, datasets):
    torch.manual_seed(0)
    model = build_model(_cfg(root)).eval()
    items = [ds[i] for ds in datasets.values() for i in range(len(ds))]
    part, cfg = datasets["train"].parts[0], _cfg(root)
    items.append(build_item(part, _scene_id(part, root["paths"]["far"].stem, 0), 1, cfg))
    with torch.no_grad():
        for batch in [Batch.from_data_list([d]) for d in items] + [Batch.from_data_list(items)]:
            out = model(batch)
            for key, value in out.items():
                if torch.is_tensor(value) and value.is_floating_point():
                    assert torch.isfinite(value).all(), key
            assert out["focal_index"].numel() == batch.num_graphs

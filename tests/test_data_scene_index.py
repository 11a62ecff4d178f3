"""Scene windows and Amelia's agent/scene rules on crafted files with hand-computed answers."""

from pathlib import Path

import numpy as np
import pytest

from descent_pyg.core.config import SceneConfig
from descent_pyg.data.amelia_csv import read_track_file
from descent_pyg.data.criticality import score_scene
from descent_pyg.data.scene_index import SceneIndex, build_airport_index, window_rules
from test_data_fixtures import track, write_csv

LIMITS = {"limits": {"Altitude": {"min": 0.0, "max": 200.0}}}
NO_HOLD = np.zeros((0, 2))


def _index(path: Path, **cfg: int) -> SceneIndex:
    return SceneIndex.build([read_track_file(path, LIMITS)], SceneConfig(**cfg), NO_HOLD)


@pytest.fixture(scope="module")
def gap_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """62 unique frames with a gap (0..29, 40..71) -> 3 windows.

    A: aircraft, all frames, all ORG -> kept and valid everywhere.
    B: vehicle, misses the last unique frame -> kept in windows 0 and 1 only.
    C: aircraft with one ORG point in every history -> kept, never valid.
    D: unknown type, misses unique frame index 30 (inside every window) -> kept, valid, mask False there.
    """
    frames = list(range(30)) + list(range(40, 72))
    c_org = [i == 5 or i >= 12 for i in range(62)]
    rows = (track(1, frames) + track(2, frames[:61], typ=1, y=0.5) + track(3, frames, org=c_org, y=1.0)
            + track(4, frames[:30] + frames[31:], typ=2, y=1.5))
    return write_csv(tmp_path_factory.mktemp("gap") / "KBOS_1_1672531200.csv", rows)


def test_windows_and_agents(gap_file: Path) -> None:
    index = _index(gap_file)
    assert len(index) == 3
    assert index.num_agents.tolist() == [4, 4, 3]
    assert index.agent_valid.tolist() == [True, True, False, True] * 2 + [True, False, True]
    s2 = index.scene(2)
    assert s2.agent_ids.tolist() == [1, 3, 4] and s2.start_frame == 2 and s2.unix_epoch == 1672531202
    assert s2.seq.shape == (3, 60, 9) and s2.mask.shape == (3, 60)


def test_interior_missing_frame_interpolated(gap_file: Path) -> None:
    s0 = _index(gap_file).scene(0)
    d = list(s0.agent_ids).index(4)
    assert not s0.mask[d, 30] and s0.mask[d, 29] and s0.mask[d, 31]
    # unique frame index 29 is Frame 29, index 31 is Frame 41 -> x 0.58 and 0.82 km, midpoint 0.70
    assert s0.seq[d, 30, 6] == pytest.approx(0.70)
    assert np.isfinite(s0.seq).all()


def test_window_count_formula(gap_file: Path) -> None:
    tf = read_track_file(gap_file, LIMITS)
    for skip, count in ((1, 3), (2, 2), (3, 1)):
        assert window_rules(tf, SceneConfig(skip=skip))["starts"].size == count  # ceil((62 - 60 + 1) / skip)


def _one_window(tmp: Path, name: str, rows: list) -> dict:
    tf = read_track_file(write_csv(tmp / f"KBOS_{name}_1672531200.csv", rows), LIMITS)
    return window_rules(tf, SceneConfig())


def test_scene_rejection_rules(tmp_path: Path) -> None:
    full = list(range(60))
    still = _one_window(tmp_path, "1", track(1, full, speed=0.0) + track(2, full, speed=0.0))
    assert still["accepted"].tolist() == [False] and still["reject"]["still"] == 1
    vehicles = _one_window(tmp_path, "2", track(1, full, typ=1) + track(2, full, typ=2))
    assert vehicles["reject"]["no_aircraft"] == 1 and not vehicles["accepted"][0]
    crowd = track(1, full) + track(2, full) + sum((track(100 + k, [30]) for k in range(39)), [])
    crowded = _one_window(tmp_path, "3", crowd)  # 41 IDs in the window, only 2 kept
    assert crowded["reject"]["agent_count"] == 1 and not crowded["accepted"][0]
    ok = _one_window(tmp_path, "4", crowd[:-1])  # 40 IDs: accepted with 2 kept agents
    assert ok["accepted"].tolist() == [True] and ok["kept"][:, 0].sum() == 2
    lonely = _one_window(tmp_path, "5", track(1, full) + track(2, range(10, 50)))
    assert lonely["reject"]["too_few_kept"] == 1 and not lonely["accepted"][0]
    interp = [False] * 60
    no_valid = _one_window(tmp_path, "6", track(1, full, org=interp) + track(2, full, org=interp))
    assert no_valid["reject"]["no_valid_agent"] == 1 and not no_valid["accepted"][0]


def test_validity_horizons(tmp_path: Path) -> None:
    """Valid needs >= 2 ORG in history, in the first 20 and in the first 50 future steps."""
    full = list(range(60))
    late = [t in (0, 1, 35, 40) for t in full]  # no ORG in future steps 0..19
    early = [t in (0, 1, 10, 11) for t in full]
    rules = _one_window(tmp_path, "7", track(1, full) + track(2, full, org=late) + track(3, full, org=early))
    assert rules["valid"][:, 0].tolist() == [True, False, True]


def test_batched_scores_match_reference(tmp_path: Path) -> None:
    from descent_pyg.data.bench import write_synthetic_hour_file
    path = write_synthetic_hour_file(tmp_path / "KBOS_1_1672531200.csv", n_agents=6, n_frames=400, seed=3)
    hold = np.array([[0.0, 0.0], [0.5, -0.5], [-1.0, 1.0]])
    tf = read_track_file(path, None)
    index = SceneIndex.build([tf], SceneConfig(), hold)
    assert len(index) > 100
    for i in range(0, len(index), 37):
        sc = index.scene(i)
        ref = score_scene(sc.seq, sc.mask, sc.valid, sc.agent_types, hold)
        np.testing.assert_allclose(sc.scores, ref["agent"], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(list(sc.scene_scores.values()), ref["scene"], rtol=1e-9, atol=1e-9)
    assert (index.agent_scores[:, 1] > 0).any()


def test_save_load_airport_index(gap_file: Path, tmp_path: Path) -> None:
    root = tmp_path / "root"
    csv_dir = root / "raw_trajectories" / "kbos"
    csv_dir.mkdir(parents=True)
    (csv_dir / gap_file.name).write_text(gap_file.read_text())
    first = build_airport_index(root, "KBOS", SceneConfig(), NO_HOLD)
    assert (root / "scene_index" / "kbos.npz").is_file()
    again = build_airport_index(root, "KBOS", SceneConfig(), NO_HOLD)
    assert again.stats == {} and len(again) == len(first) == 3  # loaded, not rebuilt
    np.testing.assert_array_equal(again.agent_idx, first.agent_idx)
    assert again.scene(1).agent_ids.tolist() == first.scene(1).agent_ids.tolist()
    other = build_airport_index(root, "KBOS", SceneConfig(skip=2), NO_HOLD)
    assert len(other) == 2


def test_cached_index_reads_the_files_where_the_data_root_is_now(gap_file: Path, tmp_path: Path,
                                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    """An index built with a relative data root, loaded from another working directory after the data moved."""
    import shutil
    csv_dir = tmp_path / "work" / "out" / "data" / "raw_trajectories" / "kbos"
    csv_dir.mkdir(parents=True)
    shutil.copy2(gap_file, csv_dir / gap_file.name)
    monkeypatch.chdir(tmp_path / "work")
    ids = build_airport_index(Path("out/data"), "KBOS", SceneConfig(), NO_HOLD).scene(1).agent_ids.tolist()
    shutil.move(str(tmp_path / "work" / "out"), str(tmp_path / "moved"))  # copy2/move keep sizes and mtimes
    monkeypatch.chdir(tmp_path)
    again = build_airport_index(Path("moved/data"), "KBOS", SceneConfig(), NO_HOLD)
    assert again.stats == {}  # loaded from the cache, not rebuilt
    assert again.paths == [Path("moved/data/raw_trajectories/kbos") / gap_file.name]
    assert again.scene(1).agent_ids.tolist() == ids


def test_bad_skip_raises(gap_file: Path) -> None:
    from descent_pyg.core.errors import DescentInputError
    with pytest.raises(DescentInputError, match="skip"):
        _index(gap_file, skip=0)


def test_track_cache_keeps_recent_files_within_its_bytes(gap_file: Path, tmp_path: Path) -> None:
    """The on-demand track cache is least-recently-used and bounded by bytes, not by a file count."""
    from descent_pyg.data.scene_index import _CSR_KEYS, track_bytes
    paths = []
    for i in range(3):
        p = tmp_path / f"KBOS_{i + 1}_{1672531200 + 3600 * i}.csv"
        p.write_text(gap_file.read_text())
        paths.append(p)
    reads: list = []

    def loader(p: Path):
        reads.append(p.name)
        return read_track_file(p, LIMITS)

    built = SceneIndex.build_streaming(paths, loader, SceneConfig(), NO_HOLD)
    arrays = {k: getattr(built, k) for k in _CSR_KEYS}
    one = track_bytes(read_track_file(paths[0], LIMITS))
    index = SceneIndex(paths, SceneConfig(), arrays, loader=loader, cache_bytes=2 * one)  # room for two files
    first_of = [int(np.flatnonzero(index.scene_file == f)[0]) for f in range(3)]
    reads.clear()
    for f in (0, 1, 0, 2, 0, 1):  # 2 evicts 1 (0 was used more recently); 1 then evicts 2
        index.scene(first_of[f])
    assert reads == [paths[0].name, paths[1].name, paths[2].name, paths[1].name]
    tiny = SceneIndex(paths, SceneConfig(), arrays, loader=loader, cache_bytes=1)  # smaller than one file: keeps one
    reads.clear()
    tiny.scene(first_of[0]), tiny.scene(first_of[0]), tiny.scene(first_of[1])
    assert reads == [paths[0].name, paths[1].name]

"""Splits (day / random), focal selection, Amelia export."""

import datetime as dt
import pickle
import random
from pathlib import Path

import numpy as np
import pytest

from descent_pyg.core.config import SceneConfig
from descent_pyg.data.amelia_csv import read_track_file
from descent_pyg.data.export_amelia import export_amelia
from descent_pyg.data.focal import select_focal
from descent_pyg.data.scene_index import SceneIndex
from descent_pyg.data.splits import make_splits, read_split, write_splits
from test_data_fixtures import track, write_csv

JAN1 = int(dt.datetime(2023, 1, 1, tzinfo=dt.timezone.utc).timestamp())


def _stems(days: int = 8, per_day: int = 5) -> list:
    return [f"KBOS_{d * per_day + h + 1}_{JAN1 + d * 86400 + h * 3600}" for d in range(days) for h in range(per_day)]


def test_day_split_reproduces_reference_procedure() -> None:
    stems = _stems()
    parts = make_splits("KBOS", stems, "day", seed=42)
    files = sorted(stems, key=lambda s: int(s.split("_")[1]))
    random.seed(42)
    random.shuffle(files)
    np.random.seed(42)
    chosen = set(np.random.choice(np.arange(1, 9), 6, replace=False).tolist())
    tv = [f for f in files if int(f.split("_")[2]) // 86400 - JAN1 // 86400 + 1 in chosen]
    assert parts["train"] == [f"kbos/{f}" for f in tv[:21]] and parts["val"] == [f"kbos/{f}" for f in tv[21:]]
    test_days = {dt.datetime.fromtimestamp(int(e.split("_")[-1]), dt.timezone.utc).day for e in parts["test"]}
    assert len(parts["test"]) == 10 and not test_days & chosen
    assert make_splits("KBOS", list(reversed(stems)), "day") == parts  # order of input does not matter


def test_random_split_ratios_and_files(tmp_path: Path) -> None:
    parts = make_splits("KSFO", _stems(10, 10), "random")
    assert [len(parts[k]) for k in ("train", "val", "test")] == [70, 10, 20]
    assert len(set(sum(parts.values(), []))) == 100
    write_splits(tmp_path, "KSFO", parts, "random")
    write_splits(tmp_path, "KBOS", make_splits("KBOS", _stems(2, 5), "random"), "random")
    assert (tmp_path / "splits" / "train_splits" / "ksfo_random.txt").read_text().startswith("ksfo/KBOS_")
    both = read_split(tmp_path, ["KSFO", "KBOS"], "train", "random")
    assert len(both) == 70 + 7 and both[-1].startswith("kbos/")


class _Scene:
    valid = np.array([True, False, True, True, True, True, True, True])
    scores = np.array([[0, 0, c] for c in (1.0, 99.0, 5.0, 3.0, 7.0, 2.0, 6.0, 4.0)])


def test_focal_strategies() -> None:
    rng = np.random.default_rng(0)
    assert select_focal(_Scene(), "critical", rng) == 4           # 99 is invalid
    picks = {select_focal(_Scene(), "amelia_top5", rng) for _ in range(200)}
    assert picks == {4, 6, 2, 7, 3}                                # top-5 valid: 7, 6, 5, 4, 3
    picks = {select_focal(_Scene(), "random", np.random.default_rng(s)) for s in range(200)}
    assert picks == {0, 2, 3, 4, 5, 6, 7}
    assert select_focal(_Scene(), "random", np.random.default_rng(5)) == select_focal(
        _Scene(), "random", np.random.default_rng(5))


def test_export_amelia_pickles(tmp_path: Path) -> None:
    frames = list(range(61))
    path = write_csv(tmp_path / "KBOS_1_1672531200.csv", track(1, frames) + track(2, frames, typ=1, y=0.2))
    empty = write_csv(tmp_path / "KBOS_2_1672534800.csv", track(1, range(30)) + track(2, range(30)))
    files = [read_track_file(p, None) for p in (path, empty)]
    index = SceneIndex.build(files, SceneConfig(), np.zeros((0, 2)))
    assert export_amelia(index, tmp_path / "out") == {"pickles": 2, "blacklisted": 1}
    folder = tmp_path / "out" / "proc_full_scenes" / "kbos" / "KBOS_1_1672531200"
    assert sorted(p.name for p in folder.iterdir()) == ["000000_n-2.pkl", "000001_n-2.pkl"]
    rec = pickle.loads((folder / "000001_n-2.pkl").read_bytes())
    assert rec["agent_sequences"].shape == (2, 60, 9) and rec["agent_sequences"].dtype == np.float64
    assert rec["agent_ids"] == [1, 2] and rec["agent_types"] == [0, 1] and rec["airport_id"] == "kbos"
    assert rec["agent_masks"].dtype == bool and rec["agent_valid"].tolist() == [True, True]
    assert rec["time_meta"]["unix_epoch"] == 1672531201 and rec["time_meta"]["timezone"] == "America/New_York"
    assert set(rec["meta"]["agent_order"]) == {"random", "interactive", "critical"}
    assert (tmp_path / "out" / "proc_full_scenes" / "blacklist" / "kbos.txt").read_text() == "KBOS_2_1672534800\n"


def test_bad_split_type() -> None:
    from descent_pyg.core.errors import DescentInputError
    with pytest.raises(DescentInputError):
        make_splits("KBOS", _stems(), "month")

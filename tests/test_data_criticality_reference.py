"""Scores and agent orders against the public AmeliaScenes ``SceneProcessor`` (tests/data fixture, 557 scenes).

``--amelia-compat`` must reproduce every scene, agent, component and order; the default mode may differ
only in scenes holding an agent-window with absent frames (the reference's row shift, data/amelia_compat.py).
"""

import argparse
import gzip
import json
import pickle
import shutil
from pathlib import Path
from typing import Dict, List

import numpy as np
import pytest

from descent_pyg.cli import scenes_cmd
from descent_pyg.data import amelia_compat
from descent_pyg.data.amelia_csv import read_track_file
from descent_pyg.data.criticality import AGENT_SCORE_NAMES, SCENE_SCORE_NAMES

FIXTURE = Path(__file__).parent / "data" / "amelia_reference_ksfo_seed11"
STEM = "KSFO_1_1678017600"
RTOL = 1e-6
# numpy's default argsort keeps ties in order on some CPUs only; the reference was written on one that reverses them
TIES_AS_REFERENCE = np.argsort(np.array([1.0, 1.0, 0.0, 0.0])).tolist() == [3, 2, 1, 0]


@pytest.fixture(scope="module")
def root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The fixture unpacked into an Amelia-layout data root."""
    out = tmp_path_factory.mktemp("amelia_ref")
    for src, dst in ((f"{STEM}.csv.gz", f"raw_trajectories/ksfo/{STEM}.csv"),
                     ("semantic_graph.pkl.gz", "graph_data_a10v01os/ksfo/semantic_graph.pkl")):
        (out / dst).parent.mkdir(parents=True, exist_ok=True)
        with gzip.open(FIXTURE / src, "rb") as fin, open(out / dst, "wb") as fout:
            shutil.copyfileobj(fin, fout)
    (out / "assets" / "ksfo").mkdir(parents=True)
    shutil.copy(FIXTURE / "limits.json", out / "assets" / "ksfo" / "limits.json")
    return out


@pytest.fixture(scope="module")
def reference() -> List[Dict]:
    with gzip.open(FIXTURE / "reference_scores.json.gz", "rt") as fh:
        return json.load(fh)["scenes"]


def _export(root: Path, out: Path, compat: bool) -> List[Dict]:
    parser = argparse.ArgumentParser()
    scenes_cmd.register(parser.add_subparsers())
    argv = ["scenes", "--data-root", str(root), "--airport", "KSFO", "--skip", "5", "--json",
            "--export-amelia", str(out)]
    args = parser.parse_args(argv + (["--amelia-compat"] if compat else []))
    assert args.func(args) == 0
    files = sorted((out / "proc_full_scenes" / "ksfo" / STEM).glob("*.pkl"))
    recs = []
    for f in files:
        with open(f, "rb") as fh:
            recs.append(pickle.load(fh))
    return recs


def _differing(rec: Dict, ref: Dict) -> List[str]:
    """Names of the components (``scene.<name>`` / ``agent.<name>``) that differ by more than RTOL."""
    out = []
    for group, names in (("scene_scores", SCENE_SCORE_NAMES), ("agent_scores", AGENT_SCORE_NAMES)):
        for name in names:
            got, want = np.atleast_1d(rec["meta"][group][name]), np.atleast_1d(ref[group][name])
            if got.shape != want.shape or not np.allclose(got, want, rtol=RTOL, atol=0.0):
                out.append(f"{group.split('_')[0]}.{name}")
    return out


def _orders_agree(rec: Dict, ref: Dict) -> bool:
    for name, key in (("random", None), ("interactive", "interactive"), ("critical", "critical")):
        got, want = list(rec["meta"]["agent_order"][name]), ref["agent_order"][name]
        if got == want:
            continue
        scores = np.asarray(ref["agent_scores"][key]) if key else None
        if scores is None or TIES_AS_REFERENCE or np.unique(scores).size == scores.size:
            return False
        if not np.array_equal(scores[got], scores[want]):  # same up to the order of tied agents
            return False
    return True


def test_compat_reproduces_the_reference(root: Path, reference: List[Dict], tmp_path: Path) -> None:
    recs = _export(root, tmp_path / "compat", compat=True)
    assert len(recs) == len(reference) == 557
    for rec, ref in zip(recs, reference):
        assert rec["scenario_id"] == ref["scenario_id"] and rec["agent_ids"] == ref["agent_ids"]
        assert _differing(rec, ref) == [], (ref["scenario_id"], _differing(rec, ref))
        assert _orders_agree(rec, ref), ref["scenario_id"]


def test_default_differs_only_where_the_reference_shifts_rows(root: Path, reference: List[Dict],
                                                              tmp_path: Path) -> None:
    recs = _export(root, tmp_path / "default", compat=False)
    tf = read_track_file(root / "raw_trajectories" / "ksfo" / f"{STEM}.csv")
    row_of = {int(a): k for k, a in enumerate(tf.agent_ids)}
    differing = []
    assert len(recs) == len(reference)
    for rec, ref in zip(recs, reference):
        assert rec["agent_ids"] == ref["agent_ids"]
        if not _differing(rec, ref):
            continue
        differing.append(ref["scenario_id"])
        start = int(rec["time_meta"]["unix_epoch"]) - tf.unix_start  # position of the window in the file
        agents = np.array([row_of[a] for a in rec["agent_ids"]])
        assert amelia_compat.shifted(tf, agents, np.full(agents.size, start), 60).any(), ref["scenario_id"]
    assert 0 < len(differing) <= 40  # 34 with this fixture, all of them shifted scenes


def test_row_layout_slices_by_frame_number() -> None:
    present = np.array([True, True, False, True, True])
    # past frame L the empty row goes to the end: later reports move one step earlier
    assert amelia_compat.row_layout(np.arange(100, 105), present).tolist() == [0, 1, 3, 4, -1]
    # below frame L it lands at row `frame`, which is the right place only in the file's first window
    assert amelia_compat.row_layout(np.arange(0, 5), present).tolist() == [0, 1, -1, 3, 4]
    # a file-wide frame gap (3..9) inserts rows too (at rows 3, 4, ...), pushing reports out of the window
    assert amelia_compat.row_layout(np.array([0, 1, 2, 10, 11]), np.ones(5, bool)).tolist() == [0, 1, 2, -1, -1]
    assert amelia_compat.row_layout(np.array([50, 51, 52, 60, 61]), np.ones(5, bool)).tolist() == [0, 1, 2, 3, 4]


def test_row_valid_counts_rows_not_frames() -> None:
    present = np.zeros((1, 12), bool)
    present[0, [0, 1, 2, 9, 10, 11]] = True
    org = present.copy()
    # by frame the future (steps 4..11) holds 3 reports; by row, rows 4..5 hold only 2 and rows 2..3 count as history
    assert amelia_compat.row_valid(present, org, 4, [8], 3).tolist() == [False]
    assert amelia_compat.row_valid(present, org, 4, [8], 2).tolist() == [True]
    org[0, 10] = False
    assert amelia_compat.row_valid(present, org, 4, [8], 2).tolist() == [False]

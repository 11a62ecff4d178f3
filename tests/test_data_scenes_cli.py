"""``descent scenes`` on a small data root (real shipped KBOS map for the hold lines)."""

import argparse
import json
from pathlib import Path

import pytest

from descent_pyg.cli import scenes_cmd
from descent_pyg.data.bench import write_synthetic_hour_file


def test_scenes_cli_json_and_export(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    root = tmp_path / "root"
    for k in range(2):
        write_synthetic_hour_file(root / "raw_trajectories" / "kbos" / f"KBOS_{k + 1}_{1672531200 + 3600 * k}.csv",
                                  n_agents=5, n_frames=200, seed=k)
    parser = argparse.ArgumentParser()
    scenes_cmd.register(parser.add_subparsers())
    args = parser.parse_args(["scenes", "--data-root", str(root), "--airport", "kbos", "--json",
                              "--export-amelia", str(tmp_path / "out"), "--write-splits"])
    assert args.func(args) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["files"] == 2 and report["scenes"] > 0 and report["airport"] == "KBOS"
    assert report["export"]["pickles"] == report["scenes"]
    assert sum(report["splits"]["random"].values()) == report["files_with_scenes"]
    assert set(report["critical_percentiles"]) >= {"50", "90"}
    assert (root / "splits" / "test_splits" / "kbos_day.txt").is_file()

"""The experiment grid end to end on a small simulated root: real CLI subprocesses, real training and scoring,
the merge, the paired report; plus the paired bootstrap on arrays with a known answer."""

import json
import os
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from descent_pyg.cli.main import build_parser
from descent_pyg.experiments.grid import grid, spec
from descent_pyg.experiments.paired import align, paired_bootstrap

REPO = Path(__file__).resolve().parents[1]
# a small model and few scenes, on top of the grid's own overrides
TINY = ["data.scene_stride=150", "data.max_scenes_per_split=16", "data.max_val_scenes=8", "train.batch_size=8",
        "train.cache_scenes=0", "model.hidden_dim=16", "model.num_heads=2", "model.motion_layers=1",
        "model.scene_layers=1", "model.decoder_depth=1", "sampler.forward_depth={taxiway: 4, runway: 4, hold_line: 4}",
        "sampler.backward_depth=1"]


def _sets(items):
    return [a for item in items for a in ("--set", item)]


def _cli(args, timeout=600):
    proc = subprocess.run([sys.executable, "-m", "descent_pyg.cli.main", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=REPO)
    assert proc.returncode == 0, f"exit {proc.returncode}\nstdout:\n{proc.stdout[-3000:]}\nstderr:\n{proc.stderr[-3000:]}"
    return proc.stdout


def test_paired_bootstrap_finds_a_known_difference_and_no_difference():
    rng = np.random.default_rng(0)
    b = rng.gamma(2.0, 40.0, size=(3, 400))
    a = b - 5.0 + rng.normal(0.0, 2.0, size=b.shape)
    d = paired_bootstrap(a, b, "known")
    assert abs(d.mean + 5.0) < 0.5 and d.low < -5.0 < d.high and d.excludes_zero
    assert (d.seeds, d.scenes) == (3, 400)
    same = paired_bootstrap(b + rng.normal(0.0, 2.0, size=b.shape), b, "none")
    assert same.low < 0.0 < same.high and not same.excludes_zero
    assert paired_bootstrap(a, b, "known") == d  # seeded by the name: the report is reproducible


def test_paired_bootstrap_drops_undefined_scenes_and_rejects_bad_shapes():
    a = np.array([[1.0, np.nan, 3.0], [1.0, 2.0, 3.0]])
    d = paired_bootstrap(a, np.zeros((2, 3)), "nan")
    assert d.scenes == 2 and d.mean == pytest.approx(2.0)
    with pytest.raises(ValueError, match="shapes"):
        paired_bootstrap(np.zeros((2, 3)), np.zeros((3, 2)), "bad")
    with pytest.raises(ValueError, match="no scene"):
        paired_bootstrap(np.full((1, 2), np.nan), np.zeros((1, 2)), "empty")
    ia, ib = align(["a", "b", "c"], ["c", "x", "a"])
    assert ia.tolist() == [0, 2] and ib.tolist() == [2, 0]


def test_grid_is_seed_major_with_fixed_epochs_and_no_time_budget(tmp_path):
    runs = grid("ablation", [1, 2, 3])
    trained = [r for r in runs if not r.is_baseline]
    assert [r.run_id for r in runs[:2]] == ["kmdw_baselines", "ksfo_baselines"]
    assert len(trained) == 2 * 4 * 3 and [r.seed for r in trained[:8]] == [1] * 8
    assert {r.run_id for r in trained} >= {"kmdw_prs_s1", "ksfo_topk_s3", "kmdw_no_map_s2"}
    ov = spec("ablation", "KSFO", "radius", 2).config_overrides(tmp_path, tmp_path / "r", 5)
    assert ov["train.max_epochs"] == 5 and ov["train.max_minutes"] == 0.0 and ov["train.seed"] == 2
    assert ov["sampler.name"] == "radius" and ov["data.airports"] == ["KSFO"]
    loo = spec("multi", "multi", "loo-panc", 1)
    assert loo.test_airports == ("PANC",) and "PANC" not in loo.train_airports
    with pytest.raises(Exception, match="unknown ablation cell"):
        spec("ablation", "KMDW", "nearest", 1)
    with pytest.raises(Exception, match="needs --seed"):
        spec("ablation", "KMDW", "prs", None)


def test_plan_prints_self_contained_commands_the_cli_accepts(tmp_path, sim_root_4days):
    out = _cli(["experiments", "decoder", "--data-root", str(sim_root_4days), "--out", str(tmp_path / "o"),
                "--seeds", "1", "2", "--plan", *_sets(["train.batch_size=8"])])
    lines = out.strip().splitlines()
    assert len(lines) == 1 + 3 * 2 and all(line.startswith("descent experiments run ") for line in lines)
    parser = build_parser()
    for line in lines:
        args = parser.parse_args(shlex.split(line)[1:])
        assert Path(args.data_root).is_absolute() and Path(args.out).is_absolute() and args.set == ["train.batch_size=8"]
    job_file = tmp_path / "jobs.txt"
    msg = _cli(["experiments", "decoder", "--data-root", str(sim_root_4days), "--out", str(tmp_path / "o"), "--seeds", "1",
                "--plan", str(job_file)])
    assert job_file.read_text().splitlines()[1].endswith("--seed 1") and "sbatch --array=1-4" in msg


def test_grid_trains_every_cell_merges_and_reports_paired_differences(tmp_path, sim_root_4days):
    out, results = tmp_path / "exp", tmp_path / "experiments.json"
    summary = json.loads(_cli(["experiments", "ablation", "--data-root", str(sim_root_4days), "--out", str(out),
                               "--airport", "KMDW", "--cell", "prs", "radius", "--seeds", "1", "2", "--epochs", "1",
                               "--jobs", "2", *_sets(TINY)]).strip().splitlines()[-1])
    assert summary == {"runs": 5, "failed": {}, "missing": []}
    for run_id in ("kmdw_prs_s1", "kmdw_prs_s2", "kmdw_radius_s1", "kmdw_radius_s2"):
        result = json.loads((out / "runs" / run_id / "result.json").read_text())
        assert result["status"]["epochs"] == 1 and result["status"]["ended"] == "completed"
        assert result["extra_overrides"]["model.hidden_dim"] == 16
        scenes = result["predictors"]["descent"]["scenes"]["KMDW"]["critical"]
        assert len(scenes["keys"]) == len(scenes["xy_2d/fde@50"]) > 0
    _cli(["experiments", "merge", "--out", str(out), "--results", str(results)])
    merged = json.loads(results.read_text())
    assert len(merged["runs"]) == 5 and len(merged["scene_sets"]) == 2  # KMDW random + critical, shared by all runs
    text = _cli(["experiments", "report", "--results", str(results), "--png", str(tmp_path / "paired.png"),
                 "--curves", str(tmp_path / "curves.png")])
    assert "| PRS - radius | KMDW | critical |" in text and "| PRS (default) | 2 |" in text
    assert "| constant velocity |" in text and "| kmdw_radius_s2 | 1 / 1 | completed |" in text
    assert (tmp_path / "paired.png").stat().st_size > 2000 and (tmp_path / "curves.png").stat().st_size > 2000
    assert _cli(["experiments", "report", "--results", str(results)]) == text  # deterministic
    paired = json.loads(_cli(["experiments", "report", "--results", str(results), "--json"]))["paired"]
    row = next(r for r in paired if r["focal"] == "critical" and r["metric"] == "xy_2d/fde@50" and not r["manoeuvre"])
    assert row["seeds"] == 2 and row["low"] <= row["mean"] <= row["high"]


def test_a_killed_run_resumes_from_its_last_epoch(tmp_path, sim_root_4days):
    out, epochs = tmp_path / "exp", 6
    args = ["experiments", "run", "--experiment", "ablation", "--scope", "KMDW", "--cell", "prs", "--seed", "3",
            "--data-root", str(sim_root_4days), "--out", str(out), "--epochs", str(epochs), *_sets(TINY)]
    log = out / "runs" / "kmdw_prs_s3" / "log.jsonl"
    child = subprocess.Popen([sys.executable, "-m", "descent_pyg.cli.main", *args], cwd=REPO, stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT, start_new_session=True)
    try:
        deadline = time.monotonic() + 300
        while not (log.is_file() and log.read_text().strip()) and child.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert child.poll() is None, f"finished before it could be killed:\n{child.stdout.read().decode()[-3000:]}"
        os.killpg(child.pid, signal.SIGKILL)
    finally:
        if child.poll() is None:
            os.killpg(child.pid, signal.SIGKILL)
        child.wait(timeout=30)
    done = [json.loads(line)["epoch"] for line in log.read_text().splitlines()]
    assert 1 <= len(done) < epochs and done == list(range(1, len(done) + 1))
    _cli(args)
    assert [json.loads(line)["epoch"] for line in log.read_text().splitlines()] == list(range(1, epochs + 1))
    result = json.loads((out / "runs" / "kmdw_prs_s3" / "result.json").read_text())
    assert result["status"]["epochs"] == epochs and result["status"]["ended"] == "completed"


def test_sampler_coverage_cli(sim_root_4days, tmp_path):
    """`experiments coverage`: real scenes through the grid's configs; fractions in [0, 1], top-K gives 50."""
    _cli(["experiments", "coverage", "--data-root", str(sim_root_4days), "--airport", "KMDW", "--out", str(tmp_path),
          "--set", "data.max_scenes_per_split=12"])
    cov = json.loads((tmp_path / "coverage.json").read_text())["KMDW"]
    assert set(cov) == {"prs", "radius", "topk"}
    for row in cov.values():
        assert row["scenes"] > 0 and 0.0 <= row["coverage@20"] <= 1.0 and 0.0 <= row["coverage@50"] <= 1.0
        assert row["agents"] >= 1
    assert cov["topk"]["segments"] == 50
    assert cov["prs"]["coverage@20"] > 0.5  # the reachable set holds where agents are 20 s later


def test_committed_results_hold_every_cell_at_equal_work():
    """docs/results/experiments.json: >= 3 seeds per (airport, sampler) cell, >= 2 per multi-airport cell, every
    run trained to the same planned epoch count and completed, and the paired comparisons computable."""
    from descent_pyg.experiments.compare import comparisons, families
    from descent_pyg.experiments.grid import ABLATION_AIRPORTS, MULTI_HELD_OUT

    results = json.loads((REPO / "docs" / "results" / "experiments.json").read_text())
    fams = families(results)
    for airport in ABLATION_AIRPORTS:
        for cell in ("prs", "radius", "topk"):
            assert len(fams.get((airport, cell), {})) >= 3, (airport, cell)
    for cell in ("no_map", "query", "query_radius", "query_topk"):
        assert len(fams.get(("KMDW", cell), {})) >= 3, cell
    for cell in ["joint", *(f"loo-{a.lower()}" for a in MULTI_HELD_OUT)]:
        assert len(fams[("MULTI", cell)]) >= 2, cell
    trained = [r for r in results["runs"].values() if r["spec"]["seed"] is not None]
    assert len({r["epochs_planned"] for r in trained}) == 1
    assert all(r["status"]["ended"] == "completed" and r["status"]["epochs"] == r["epochs_planned"] for r in trained)
    names = {(c.name, c.airport) for c in comparisons(fams)}
    assert {("PRS - radius", "KSFO"), ("PRS - top-K", "KMDW"), ("route - query decoder", "KMDW"),
            ("left out - single", "PANC")} <= names

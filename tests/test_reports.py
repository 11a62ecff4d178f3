"""End-to-end jobs: the quickstart CLI (tiny config) and the latency / training benchmarks on real scenes."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from conftest import tiny_config_dict
from descent_pyg.core.config import Config
from descent_pyg.reports.latency import bench_latency, bench_train
from descent_pyg.training.run import build_model

REPO = Path(__file__).resolve().parents[1]


def test_quickstart_cli_end_to_end(tmp_path):
    cfg = tiny_config_dict(tmp_path / "unused", tmp_path / "unused_run")
    del cfg["data"]["data_root"], cfg["train"]["out_dir"]
    cfg["train"]["max_epochs"] = 1
    cfg["model"]["calibration_speeds_mps"] = [1.0, 15.0]
    path = tmp_path / "qs.yaml"
    path.write_text(yaml.safe_dump(cfg))
    out = tmp_path / "qs"
    proc = subprocess.run([sys.executable, "-m", "descent_pyg.cli.main", "quickstart", "--out", str(out), "--days", "4",
                           "--hours", "1", "--config", str(path)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    summary = json.loads(proc.stdout)
    assert set(summary["mFDE@50_m"]) == {"DESCENT", "constant velocity", "map following"}
    report = out / "report"
    text = (report / "report.md").read_text()
    assert "simulated" in text and "constant velocity" in text
    assert "Mode probabilities calibrated on the validation split (< 1 m/s: T " in text and "best-mode NLL" in text
    assert (report / "learning_curve.png").stat().st_size > 1000
    assert (report / "map_kmdw.png").is_file()
    assert (report / "prs_example.png").stat().st_size > 1000 and "prs_example.png" in text
    res = json.loads((report / "results.json").read_text())["results"]
    assert res["DESCENT"]["KMDW"]["critical"]["count"] > 0
    for name in ("DESCENT", "constant velocity", "map following"):
        node = res[name]["KMDW"]["critical"]
        assert sum(n["count"] for n in node["by_manoeuvre"].values()) == node["count"] and "branch_hit" in node
    assert "| critical | turning |" in text
    assert (report / "turning_overview.png").is_file() == ("turning_overview.png" in text)


def test_latency_and_training_benchmarks(sim_root_4days):
    cfg = Config.from_dict(tiny_config_dict(sim_root_4days, "unused"))
    res = bench_latency([2, 4], data_root=sim_root_4days, airport="KMDW", repeats=1, warmup=0, cfg=cfg)
    assert [r["focal_agents"] for r in res["rows"]] == [2, 4]
    assert all(r["dense_over_sparse"] == pytest.approx(r["dense_attention_ms"] / r["transformer_conv_ms"])
               for r in res["rows"])
    assert res["parameters"] == build_model(cfg).num_parameters() and res["repeats"] == 1
    tr = bench_train(batch_size=4, steps=1, data_root=sim_root_4days, airport="KMDW",
                     cfg=Config.from_dict(tiny_config_dict(sim_root_4days, "unused")))
    assert tr["batch_size"] == 4 and tr["samples_per_s"] == pytest.approx(4 * 1000.0 / tr["step_ms"])


def test_experiment_tables_render_paper_layout(tmp_path):
    from descent_pyg.reports.experiments import render_tables

    def res(a, v):
        return {a: {s: {"xy_2d/fde@20": v / 2, "xy_2d/fde@50": v} for s in ("random", "critical")}}

    def curve(losses, lrs):
        return [{"epoch": i + 1, "val/loss": v, "lr": lr} for i, (v, lr) in enumerate(zip(losses, lrs))]

    plateau = curve([20.0, 12.0, 10.0, 10.5, 10.2], [1e-3, 1e-3, 1e-3, 1e-4, 1e-5])
    ablation = {"ablation": {"KBOS": {s: {"results": res("KBOS", v), "curve": plateau}
                                      for s, v in (("prs", 100.0), ("radius", 120.0))}},
                "baselines": {"KBOS": {"constant_velocity": res("KBOS", 200.0), "map_following": res("KBOS", 150.0)}}}
    multi = {"joint": {"results": {**res("KBOS", 110.0), **res("PANC", 90.0)}, "curve": plateau},
             "loo": {"PANC": {"results": res("PANC", 95.0), "curve": curve([20.0, 16.0], [1e-3, 1e-3])}}}
    text = render_tables(ablation, multi)
    assert "| ablation KBOS: prs | 5 | 1e-05 | 3 (10.00) | -49.0 % |" in text
    assert "| multi-airport: leave-PANC-out | 2 | 1e-03 | 2 (16.00) | -20.0 % |" in text
    assert "| prs | 100.0 |" in text and "| radius | 120.0 |" in text and "| topk | – |" in text
    assert "| constant_velocity | critical | 100.0 / 200.0 |" in text
    assert "| joint | 110.0 / 110.0 | 90.0 / 90.0 |" in text
    assert "| leave-PANC-out (trained on the other nine) | – | 95.0 / 95.0 |" in text
    from descent_pyg.reports.experiments import curves_png

    assert curves_png(ablation, multi, tmp_path / "curves.png").stat().st_size > 1000


def test_packaged_quickstart_config_is_the_repo_config():
    """The wheel carries a copy of configs/cpu/quickstart.yaml (package data cannot reach configs/)."""
    assert (REPO / "configs" / "cpu" / "quickstart.yaml").read_text() == \
        (REPO / "descent_pyg" / "assets" / "quickstart.yaml").read_text()


def test_ablation_gives_every_sampler_the_same_epochs(sim_root_4days, tmp_path):
    """`experiments ablation --epochs N`: the real configs and trainer, tiny data; each model trains N epochs."""
    from descent_pyg.reports.experiments import render_tables, run_ablation

    for sampler in ("prs", "topk"):  # one call per sampler, as parallel processes would run them
        res = run_ablation(sim_root_4days, tmp_path / "abl", minutes=5.0, airports=["KMDW"], samplers=(sampler,),
                           max_scenes=16, epochs=1)
    for sampler in ("prs", "topk"):
        run = res["ablation"]["KMDW"][sampler]
        assert [r["epoch"] for r in run["curve"]] == [1]
        assert run["results"]["KMDW"]["critical"]["count"] > 0
    assert set(res["baselines"]["KMDW"]) == {"constant_velocity", "map_following"}
    assert "| prs |" in render_tables(json.loads((tmp_path / "abl" / "ablation.json").read_text()), None)
    # --resume continues a finished run to the larger epoch cap; the other sampler's entry is kept
    res = run_ablation(sim_root_4days, tmp_path / "abl", minutes=5.0, airports=["KMDW"], samplers=("prs",),
                       max_scenes=16, epochs=2, resume=True)
    assert [r["epoch"] for r in res["ablation"]["KMDW"]["prs"]["curve"]] == [1, 2]
    assert [r["epoch"] for r in res["ablation"]["KMDW"]["topk"]["curve"]] == [1]


def test_merge_json_keeps_other_keys_and_replaces_below_depth(tmp_path):
    from descent_pyg.reports.experiments import merge_json

    path = tmp_path / "multi.json"
    merge_json(path, {"loo": {"KMDW": {"a": 1, "b": 2}}}, depth=1)
    merge_json(path, {"loo": {"PANC": {"a": 3}}}, depth=1)
    merged = merge_json(path, {"loo": {"KMDW": {"a": 5}}, "joint": {"c": 1}}, depth=1)
    assert merged == {"loo": {"KMDW": {"a": 5}, "PANC": {"a": 3}}, "joint": {"c": 1}}
    assert json.loads(path.read_text()) == merged


def test_multi_single_airport_models_fill_the_comparison_row(sim_root_4days, tmp_path):
    """`experiments multi --no-joint --held-out --single KMDW`: one single-airport model, scored and tabled."""
    from descent_pyg.reports.experiments import render_tables, run_multi

    res = run_multi(sim_root_4days, tmp_path / "multi", minutes=5.0, held_out=(), airports=["KMDW"], max_scenes=16,
                    epochs=1, joint=False, single=["KMDW"], overrides={"train.lr_patience": 3})
    assert set(res) == {"single"} and res["single"]["KMDW"]["results"]["KMDW"]["critical"]["count"] > 0
    from descent_pyg.training.checkpoints import load_checkpoint

    assert load_checkpoint(tmp_path / "multi" / "single_kmdw" / "best.pt")["config"]["train"]["lr_patience"] == 3
    joint = {"results": res["single"]["KMDW"]["results"], "curve": res["single"]["KMDW"]["curve"]}
    text = render_tables(None, {**res, "joint": joint})
    assert "| single-airport (same scenes) |" in text and "| single-airport: KMDW | 1 |" in text


def test_sampler_coverage_cli(sim_root_4days, tmp_path):
    """`experiments coverage`: real scenes through the ablation configs; fractions in [0, 1], top-K gives 50."""
    proc = subprocess.run([sys.executable, "-m", "descent_pyg.cli.main", "experiments", "coverage", "--data-root",
                           str(sim_root_4days), "--airport", "KMDW", "--out", str(tmp_path), "--max-scenes", "12"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    cov = json.loads((tmp_path / "coverage.json").read_text())["KMDW"]
    assert set(cov) == {"prs", "radius", "topk"}
    for row in cov.values():
        assert row["scenes"] > 0 and 0.0 <= row["coverage@20"] <= 1.0 and 0.0 <= row["coverage@50"] <= 1.0
    assert cov["topk"]["segments"] == 50
    assert cov["prs"]["coverage@20"] > 0.5  # the reachable set holds where agents are 20 s later

"""End-to-end jobs: the quickstart CLI (tiny config) and the latency / training benchmarks on real scenes."""

import json
import subprocess
import sys

import pytest
import yaml

from conftest import tiny_config_dict
from descent_pyg.core.config import Config
from descent_pyg.reports.latency import bench_latency, bench_train
from descent_pyg.training.run import build_model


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

"""``descent maps list|render`` and ``descent bench latency|train|live`` as a user runs them: real subprocesses on
small data (the shipped maps, one simulated KMDW root, a tiny model), checked for what they report."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path
from typing import List

import pytest
import yaml

from conftest import tiny_config_dict
from descent_pyg.core.airports import AIRPORTS, get_airport
from descent_pyg.core.config import Config
from descent_pyg.training.run import build_model

REPO = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "OMP_NUM_THREADS": "1"}


def _descent(*args: str, timeout: int = 300) -> subprocess.CompletedProcess:
    proc = subprocess.run([sys.executable, "-m", "descent_pyg.cli.main", *args], capture_output=True, text=True,
                          timeout=timeout, env=ENV, cwd=REPO)
    assert proc.returncode == 0, f"descent {' '.join(args)}: exit {proc.returncode}\n{proc.stderr[-3000:]}"
    return proc


@pytest.fixture(scope="module")
def tiny_yaml(sim_root_4days, tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("bench") / "tiny.yaml"
    path.write_text(yaml.safe_dump(tiny_config_dict(sim_root_4days, "unused")))
    return path


def _parameters(config: Path) -> int:
    return build_model(Config.from_dict(yaml.safe_load(config.read_text()))).num_parameters()


def test_maps_list_names_every_registry_airport() -> None:
    rows = [json.loads(line) for line in _descent("maps", "list", "--json").stdout.splitlines()]
    assert [r["airport"] for r in rows] == list(AIRPORTS) and len(rows) >= 10
    for row in rows:
        ap = get_airport(row["airport"])
        assert (row["ref_lat"], row["ref_lon"], row["max_alt_ft"]) == (ap.ref_lat, ap.ref_lon, ap.max_alt_ft)
        assert row["fence_vertices"] == sum(len(f) for f in ap.fences) > 2
    text = _descent("maps", "list").stdout.splitlines()
    assert [line.split()[0] for line in text] == list(AIRPORTS)


def test_maps_render_writes_a_png(tmp_path: Path) -> None:
    out = tmp_path / "kmdw.png"
    proc = _descent("maps", "render", "--airport", "kmdw", "--out", str(out), "--cache-dir", str(tmp_path / "cache"))
    assert json.loads(proc.stdout) == {"airport": "KMDW", "out": str(out)}
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000


def test_bench_latency(sim_root_4days, tiny_yaml: Path) -> None:
    res = json.loads(_descent("bench", "latency", "--agents", "2", "4", "--repeats", "1", "--data-root",
                              str(sim_root_4days), "--airport", "KMDW", "--config", str(tiny_yaml), "--json").stdout)
    assert [r["focal_agents"] for r in res["rows"]] == [2, 4] and res["repeats"] == 1
    assert res["parameters"] == _parameters(tiny_yaml) and res["device"] == "cpu"
    small, large = res["rows"]
    assert 2 <= small["agents"] <= large["agents"] and small["segments"] < large["segments"]
    for r in res["rows"]:
        assert r["tokens_per_scene"] == pytest.approx((r["agents"] + r["segments"]) / r["focal_agents"])
        assert r["dense_over_sparse"] == pytest.approx(r["dense_attention_ms"] / r["transformer_conv_ms"])
        assert all(math.isfinite(r[k]) and r[k] > 0 for k in ("transformer_conv_ms", "dense_attention_ms"))


def test_bench_train(sim_root_4days, tiny_yaml: Path) -> None:
    res = json.loads(_descent("bench", "train", "--batch-size", "4", "--steps", "1", "--data-root",
                              str(sim_root_4days), "--airport", "KMDW", "--config", str(tiny_yaml)).stdout)
    assert res["batch_size"] == 4 and res["parameters"] == _parameters(tiny_yaml)
    assert res["samples_per_s"] == pytest.approx(4 * 1000.0 / res["step_ms"]) and math.isfinite(res["step_ms"])
    assert res["segments_per_scene"] > 1


def test_bench_live(sim_root_4days, tiny_yaml: Path) -> None:
    res = json.loads(_descent("bench", "live", "--agents", "2", "3", "--configs", str(tiny_yaml), "--data-root",
                              str(sim_root_4days), "--airport", "KMDW", "--repeats", "2", "--window-s", "900",
                              "--context-agents", "0", "4", "--json").stdout)
    rows: List[dict] = res["rows"]
    assert res["airport"] == "KMDW" and res["repeats"] == 2 and res["busiest_second_agents"] >= 3
    assert [(r["requested"], r["context_agents"]) for r in rows] == [(2, 0), (2, 4), (3, 0), (3, 4)]
    for r in rows:
        assert r["model"] == "tiny (untrained)" and r["parameters"] == _parameters(tiny_yaml)
        assert r["agents"] == r["requested"] and r["seconds_pooled"] >= 1
        assert 0 < r["tick_median_s"] <= r["tick_p95_s"] and r["ratio_to_tick_p95"] == pytest.approx(r["tick_p95_s"])

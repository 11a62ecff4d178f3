"""Crash-safe training (SIGKILL mid-run + resume == uninterrupted), corrupted checkpoints, NaN guard, determinism."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Dict

import numpy as np
import pytest
import torch

from descent_pyg.core.config import Config
from descent_pyg.core.errors import DescentInputError
from descent_pyg.data.amelia_csv import list_track_files, read_track_file
from descent_pyg.reliability.seeds import tiny_config_dict
from descent_pyg.sim.simulate import simulate
from descent_pyg.training.checkpoints import load_checkpoint
from descent_pyg.training.run import run_training
from descent_pyg.training.trainer import TrainingDiverged

EPOCHS = 3
CHILD = """
import sys, torch
torch.set_num_threads(1)
from descent_pyg.core.config import Config
from descent_pyg.training.run import run_training
import json
run_training(Config.from_dict(json.loads(sys.argv[1])), sys.argv[2], resume=True)
"""


def _cfg_dict(root: Path) -> Dict:
    d = tiny_config_dict(str(root))
    d["data"].update({"airports": ["KMDW"], "split_type": "day", "max_scenes_per_split": 24, "scene_stride": 50})
    d["train"].update({"max_epochs": EPOCHS, "batch_size": 4})
    return d


@pytest.fixture(scope="session")
def sim_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("rel_sim")
    simulate(["KMDW"], hours=1, days=4, start_date="2023-01-01", seed=0, out_root=root)
    return root


def _weights(path: Path) -> Dict[str, torch.Tensor]:
    return load_checkpoint(path)["model"]


def _equal(a: Dict[str, torch.Tensor], b: Dict[str, torch.Tensor]) -> bool:
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


@pytest.fixture(scope="session")
def reference_run(sim_root: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    torch.set_num_threads(1)
    out = tmp_path_factory.mktemp("ref_run")
    run_training(Config.from_dict(_cfg_dict(sim_root)), out)
    return out


def test_sigkill_resume_matches_uninterrupted(sim_root: Path, reference_run: Path, tmp_path: Path) -> None:
    arg = json.dumps(_cfg_dict(sim_root))
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen([sys.executable, "-c", CHILD, arg, str(tmp_path)], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while not (tmp_path / "last.pt").exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    assert proc.poll() is None, "run finished before it could be killed"
    proc.send_signal(signal.SIGKILL)  # epoch 1 written, epoch 2 in progress
    proc.wait()
    assert load_checkpoint(tmp_path / "last.pt")["epoch"] < EPOCHS
    done = subprocess.run([sys.executable, "-c", CHILD, arg, str(tmp_path)], env=env, capture_output=True, timeout=180)
    assert done.returncode == 0, done.stderr.decode()[-2000:]
    assert load_checkpoint(tmp_path / "last.pt")["epoch"] == EPOCHS
    assert _equal(_weights(tmp_path / "last.pt"), _weights(reference_run / "last.pt"))


@pytest.mark.parametrize("damage", ["truncate", "garbage", "empty"])
def test_corrupted_checkpoint(reference_run: Path, tmp_path: Path, damage: str) -> None:
    data = (reference_run / "last.pt").read_bytes()
    bad = {"truncate": data[: len(data) // 2], "garbage": os.urandom(4096), "empty": b""}[damage]
    path = tmp_path / "last.pt"
    path.write_bytes(bad)
    with pytest.raises(DescentInputError, match="last.pt"):
        load_checkpoint(path)


def test_nonfinite_guard(sim_root: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from descent_pyg.training import trainer as trainer_mod

    real = trainer_mod.forward_losses
    calls = {"n": 0}

    def nan_losses(*args, **kwargs):
        out, losses = real(*args, **kwargs)
        calls["n"] += 1
        losses["total"] = losses["total"] * float("nan")
        return out, losses

    monkeypatch.setattr(trainer_mod, "forward_losses", nan_losses)
    d = _cfg_dict(sim_root)
    d["train"]["max_nonfinite_steps"] = 2
    torch.set_num_threads(1)
    with pytest.raises(TrainingDiverged, match="3 steps had a non-finite loss.*max_nonfinite_steps=2"):
        run_training(Config.from_dict(d), tmp_path)
    assert calls["n"] == 3  # two skipped, the third stops the run
    assert not (tmp_path / "last.pt").exists()


def test_determinism(sim_root: Path, reference_run: Path, tmp_path: Path) -> None:
    """Same seed: bitwise-equal CSVs, scene index arrays, trained weights and evaluation metrics."""
    from descent_pyg.data.scene_index import SceneIndex
    from descent_pyg.core.config import SceneConfig
    from descent_pyg.training.evaluate import evaluate_predictor, model_from_checkpoint

    other = tmp_path / "sim2"
    simulate(["KMDW"], hours=1, days=4, start_date="2023-01-01", seed=0, out_root=other)
    a, b = list_track_files(sim_root, "KMDW"), list_track_files(other, "KMDW")
    assert [p.read_bytes() for p in a] == [p.read_bytes() for p in b]
    idx = [SceneIndex.build([read_track_file(p)], SceneConfig(skip=10), np.zeros((0, 2))) for p in (a[0], b[0])]
    for key in ("scene_start", "ptr", "agent_idx", "agent_valid", "agent_scores", "scene_scores"):
        assert np.array_equal(getattr(idx[0], key), getattr(idx[1], key)), key
    torch.set_num_threads(1)
    run_training(Config.from_dict(_cfg_dict(other)), tmp_path / "run2")
    assert _equal(_weights(tmp_path / "run2" / "last.pt"), _weights(reference_run / "last.pt"))
    metrics = []
    for run in (reference_run, tmp_path / "run2"):
        model, cfg = model_from_checkpoint(run / "last.pt")
        metrics.append(evaluate_predictor(model, cfg, other, ["KMDW"], ["random"], "val"))
    assert json.dumps(metrics[0], sort_keys=True, default=str) == json.dumps(metrics[1], sort_keys=True, default=str)


@pytest.mark.parametrize("lr", [float("nan"), float("inf"), -1.0, 0.0, -0.0, 1e308])
def test_out_of_range_lr_is_refused_naming_the_key(sim_root: Path, lr: float) -> None:
    d = _cfg_dict(sim_root)
    d["train"]["lr"] = lr
    with pytest.raises(DescentInputError, match="train.lr"):
        Config.from_dict(d, source="exp.yaml")


def test_checkpoint_with_nonfinite_weights_or_lr_is_refused(reference_run: Path, tmp_path: Path) -> None:
    from descent_pyg.training.evaluate import model_from_checkpoint

    state = torch.load(reference_run / "best.pt", map_location="cpu", weights_only=True)
    key = next(k for k, v in state["model"].items() if v.is_floating_point())
    state["model"][key] = torch.full_like(state["model"][key], float("nan"))
    torch.save(state, tmp_path / "nan.pt")
    with pytest.raises(DescentInputError, match=f"nan.pt.*model.{key}|model.{key}.*nan.pt"):
        model_from_checkpoint(tmp_path / "nan.pt")
    state = torch.load(reference_run / "best.pt", map_location="cpu", weights_only=True)
    state["config"]["train"]["lr"] = float("nan")
    torch.save(state, tmp_path / "nan_lr.pt")
    with pytest.raises(DescentInputError, match="train.lr"):
        model_from_checkpoint(tmp_path / "nan_lr.pt")
    model_from_checkpoint(reference_run / "best.pt")  # the untouched one still loads

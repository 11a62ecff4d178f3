"""Crash-safe training (SIGKILL mid-run + resume == uninterrupted), corrupted checkpoints, NaN guard, determinism."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable, Dict, Tuple

import numpy as np
import pytest
import torch
import yaml

from descent_pyg.core.config import Config
from descent_pyg.core.errors import DescentInputError
from descent_pyg.data.amelia_csv import list_track_files, read_track_file
from descent_pyg.reliability.seeds import tiny_config_dict
from descent_pyg.sim.simulate import simulate
from descent_pyg.live.runtime import load_runtime
from descent_pyg.training.calibration import calibrate_checkpoint
from descent_pyg.training.checkpoints import load_checkpoint
from descent_pyg.training.distributed import DistContext
from descent_pyg.training.evaluate import checkpoint_config, model_from_checkpoint
from descent_pyg.training.run import build_model, run_training
from descent_pyg.training.trainer import Trainer, TrainingDiverged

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
    log_path = tmp_path / "child.log"
    with open(log_path, "wb") as log_file:
        proc = subprocess.Popen([sys.executable, "-c", CHILD, arg, str(tmp_path)], env=env, stdout=log_file,
                                stderr=subprocess.STDOUT)
        try:
            deadline = time.monotonic() + 120
            while not (tmp_path / "last.pt").exists() and proc.poll() is None and time.monotonic() < deadline:
                time.sleep(0.02)
            running = proc.poll() is None
            wrote = (tmp_path / "last.pt").exists()
        finally:
            proc.kill()  # SIGKILL: epoch 1 written, epoch 2 in progress
            proc.wait(timeout=30)
    output = log_path.read_text(errors="replace")[-3000:]
    assert wrote, f"no last.pt within 120 s (exit code {proc.returncode}):\n{output}"
    assert running, f"run finished (exit code {proc.returncode}) before it could be killed:\n{output}"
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


def _damaged(reference_run: Path, out_dir: Path, where: str, value: float = float("nan")) -> Tuple[Path, str]:
    """``best.pt`` written to ``out_dir/last.pt`` with one weight (``where="model"``) or one optimiser moment filled
    with ``value``; returns the path and the field the refusal must name."""
    state = torch.load(reference_run / "best.pt", map_location="cpu", weights_only=True)
    if where == "model":
        key = next(k for k, v in state["model"].items() if v.is_floating_point())
        state["model"][key] = torch.full_like(state["model"][key], value)
        field = f"model.{key}"
    else:
        slot = sorted(state["optimizer"]["state"])[0]
        state["optimizer"]["state"][slot]["exp_avg"] = torch.full_like(state["optimizer"]["state"][slot]["exp_avg"], value)
        field = f"optimizer.state.{slot}.exp_avg"
    path = out_dir / "last.pt"
    torch.save(state, path)
    return path, field


def _resume(path: Path) -> None:
    cfg = checkpoint_config(torch.load(path, map_location="cpu", weights_only=True)["config"], str(path))
    Trainer(cfg, build_model(cfg), None, ["KMDW"], path.parent, DistContext()).resume(path)


LOADERS: Dict[str, Callable[[Path], object]] = {
    "load_checkpoint": load_checkpoint,
    "evaluate": lambda p: model_from_checkpoint(p),
    "trainer_resume": _resume,
    "calibrate_checkpoint": lambda p: calibrate_checkpoint(p, build_model(Config()), None, 8),
    "live": lambda p: load_runtime(p, "KMDW"),
}


@pytest.mark.parametrize("loader", sorted(LOADERS))
@pytest.mark.parametrize("where, value", [("model", float("nan")), ("model", float("-inf")), ("optimizer", float("nan"))])
def test_every_checkpoint_load_path_refuses_nonfinite_values(reference_run: Path, tmp_path: Path, loader: str,
                                                              where: str, value: float) -> None:
    path, field = _damaged(reference_run, tmp_path, where, value)
    with pytest.raises(DescentInputError, match="NaN or inf") as info:
        LOADERS[loader](path)
    assert info.value.field == field and info.value.file == str(path)


def test_every_checkpoint_load_path_takes_the_untouched_checkpoint(reference_run: Path, tmp_path: Path) -> None:
    path = tmp_path / "last.pt"
    path.write_bytes((reference_run / "best.pt").read_bytes())
    for name in ("load_checkpoint", "evaluate", "trainer_resume", "live"):
        LOADERS[name](path)


def test_checkpoint_with_nan_config_lr_is_refused(reference_run: Path, tmp_path: Path) -> None:
    state = torch.load(reference_run / "best.pt", map_location="cpu", weights_only=True)
    state["config"]["train"]["lr"] = float("nan")
    torch.save(state, tmp_path / "nan_lr.pt")
    with pytest.raises(DescentInputError, match="nan_lr.pt.*train.lr"):
        model_from_checkpoint(tmp_path / "nan_lr.pt")


def test_train_resume_from_a_nan_checkpoint_exits_naming_the_weight(sim_root: Path, reference_run: Path,
                                                                    tmp_path: Path) -> None:
    """``descent train --resume --out --data-root --set`` in a subprocess: a NaN weight in ``<out>/last.pt`` ends the
    run with exit 2 and one line naming the checkpoint and the weight, before any epoch."""
    (tmp_path / "run").mkdir()
    path, field = _damaged(reference_run, tmp_path / "run", "model")
    config = tmp_path / "exp.yaml"
    config.write_text(yaml.safe_dump(_cfg_dict(tmp_path / "elsewhere")))
    before = path.read_bytes()
    proc = subprocess.run([sys.executable, "-m", "descent_pyg.cli.main", "train", "--config", str(config), "--resume",
                           "--out", str(tmp_path / "run"), "--data-root", str(sim_root), "--set", "train.max_epochs=5"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2, proc.stdout[-2000:] + proc.stderr[-3000:]
    assert f"file {path}" in proc.stderr and repr(field) in proc.stderr and "NaN or inf" in proc.stderr, proc.stderr
    assert path.read_bytes() == before and not (tmp_path / "run" / "log.jsonl").exists()

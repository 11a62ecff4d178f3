"""The package as a user installs it: build the wheel, install it into a fresh virtual environment and run one
small call of every ``descent`` subcommand there, from a folder outside the checkout (``bench live`` and
``experiments coverage`` read shipped configs by name, ``train`` one given as ``configs/cpu/quickstart.yaml``).

The environment sees the system's site-packages (torch and the rest are not installed again) but its own
``descent_pyg`` is the wheel's: the test checks ``descent_pyg.__file__`` and that the shipped configs are package
data (``descent_pyg/configs``), not the checkout's ``configs/``.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Dict, List

import pytest
import yaml

REPO = Path(__file__).resolve().parents[1]
TINY = {
    "name": "tiny",
    "data": {"airports": ["KMDW"], "scene_stride": 150, "max_scenes_per_split": 8},
    "sampler": {"forward_depth": {"taxiway": 4, "runway": 4, "hold_line": 4}, "backward_depth": 1},
    "model": {"hidden_dim": 16, "num_heads": 2, "motion_layers": 1, "scene_layers": 1, "decoder_depth": 1},
    "train": {"batch_size": 8, "max_epochs": 1, "lr": 1e-3},
}
# The shipped quickstart config, trained as small as TINY.
TINY_SET = ("train.max_epochs=1", "data.max_scenes_per_split=8", "data.scene_stride=150", "model.hidden_dim=16",
            "model.num_heads=2", "model.motion_layers=1", "model.scene_layers=1", "model.decoder_depth=1")


def run(cmd: List[str], cwd: Path, env: Dict[str, str], timeout: float = 600.0) -> str:
    """Run ``cmd``; its stdout (fails with stdout and stderr shown when it exits non-zero)."""
    proc = subprocess.Popen(cmd, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        out, err = proc.communicate(timeout=timeout)
    finally:
        proc.kill()
        proc.wait()
    assert proc.returncode == 0, f"{' '.join(cmd)} exited {proc.returncode}\n{out[-3000:]}\n{err[-3000:]}"
    return out


@pytest.fixture(scope="module")
def venv(tmp_path_factory) -> Dict[str, object]:
    """A virtual environment holding the freshly built wheel; the environment variables to run it with."""
    tmp = tmp_path_factory.mktemp("wheel")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
    env.update(DESCENT_CACHE=str(tmp / "map_cache"), MPLBACKEND="Agg", OMP_NUM_THREADS="1")
    src = tmp / "src"  # a copy, so the build leaves no build/ or egg-info in the checkout
    src.mkdir()
    for name in ("setup.py", "README.md"):
        shutil.copy2(REPO / name, src / name)
    for name in ("descent_pyg", "configs"):
        shutil.copytree(REPO / name, src / name, ignore=shutil.ignore_patterns("__pycache__"))
    run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(tmp / "dist"),
         str(src)], tmp, env)
    wheel = next((tmp / "dist").glob("descent_pyg-*.whl"))
    run([sys.executable, "-m", "venv", "--system-site-packages", "--without-pip", str(tmp / "venv")], tmp, env)
    python = tmp / "venv" / "bin" / "python"
    run([sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps", "--no-index", "-q", str(wheel)],
        tmp, env)
    work = tmp / "work"
    work.mkdir()
    return {"python": python, "descent": tmp / "venv" / "bin" / "descent", "env": env, "work": work}


def test_the_venv_runs_the_wheel_not_the_checkout(venv) -> None:
    code = ("import descent_pyg, json; from descent_pyg.core.config_files import config_path; "
            "print(json.dumps([descent_pyg.__file__, str(config_path('cpu/quickstart.yaml'))]))")
    module, config = json.loads(run([str(venv["python"]), "-c", code], venv["work"], venv["env"]))
    site = Path(venv["python"]).parents[1]
    assert Path(module).is_relative_to(site) and not Path(module).is_relative_to(REPO), module
    assert Path(config).is_relative_to(site / "lib") and Path(config).parent.parent.name == "configs", config


def test_every_subcommand_works_from_the_installed_wheel(venv) -> None:
    work, env = venv["work"], venv["env"]
    (work / "tiny.yaml").write_text(yaml.safe_dump(TINY))
    times = {}

    def descent(*args: str) -> str:
        t0 = time.perf_counter()
        out = run([str(venv["descent"]), *args], work, env)
        times[" ".join(a for a in args[:3] if not a.startswith("-"))] = round(time.perf_counter() - t0, 1)
        return out

    assert "KMDW" in descent("maps", "list")
    assert json.loads(descent("maps", "stats", "--airport", "KMDW", "--json"))["airport"] == "KMDW"
    descent("simulate", "--airport", "KMDW", "--hours", "1", "--seed", "5", "--out", "sim")
    assert json.loads(descent("scenes", "--data-root", "sim", "--airport", "KMDW", "--skip", "20", "--json"))["scenes"]
    descent("inspect", "--data-root", "sim", "--airport", "KMDW", "--out", "inspect")
    # The quickstart simulates the four days (train / val / test) the model commands below use.
    descent("quickstart", "--out", "qs", "--days", "4", "--hours", "1", "--config", "tiny.yaml")
    root = "qs/data"
    descent("train", "--config", "configs/cpu/quickstart.yaml", "--data-root", root, "--out", "run",
            *[arg for kv in TINY_SET for arg in ("--set", kv)])
    assert (work / "run" / "best.pt").is_file()
    assert "DESCENT" in descent("evaluate", "--checkpoint", "run/best.pt", "--data-root", root, "--max-scenes", "4",
                                "--focal", "critical")
    descent("calibrate", "--checkpoint", "run/best.pt", "--data-root", root, "--out", "cal.pt")
    descent("bench", "live", "--agents", "2", "--repeats", "1", "--window-s", "30", "--data-root", root, "--airport",
            "KMDW", "--json")
    descent("experiments", "coverage", "--data-root", root, "--out", "exp", "--airport", "KMDW", "--set",
            "data.max_scenes_per_split=4")
    descent("fuzz", "--cases", "2", "--seed", "1")
    csv = sorted((work / root / "raw_trajectories" / "kmdw").glob("*.csv"))[0]
    lines = csv.read_text().splitlines()
    (work / "feed.csv").write_text("\n".join([lines[0]] + [r for r in lines[1:] if int(r.split(",", 1)[0]) < 12]) + "\n")
    descent("live", "--checkpoint", "qs/run/best.pt", "--airport", "KMDW", "--data-root", root, "--input", "feed.csv",
            "--out", "preds.jsonl", "--alerts", "alerts.jsonl")
    assert (work / "preds.jsonl").read_text().strip()
    descent("alerts-eval", "--checkpoint", "qs/run/best.pt", "--airport", "KMDW", "--data-root", root, "--out-dir",
            "alerts_eval", "--max-files", "1", "--max-seconds", "12", "--no-figures")
    print(json.dumps(times))

"""``descent train`` under ``torchrun --nproc_per_node=2`` (gloo on CPU, real processes): the two ranks form one
world and train; when one rank raises, the run ends in bounded time with that rank's error shown to the user."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
from pathlib import Path
import pytest
import yaml

from conftest import tiny_config_dict
from descent_pyg.training.checkpoints import load_checkpoint

REPO = Path(__file__).resolve().parents[1]
LIMIT_S = 300  # ~15-30 s alone; the loaded 2-core CI machine has needed several times that


def _torchrun(config: dict, tmp_path: Path) -> subprocess.CompletedProcess:
    """Run ``tools/train.py --config`` on two ranks; returns the finished process (a failure past ``LIMIT_S``).

    The launcher gets its own process group, killed as a whole if it outlives ``LIMIT_S`` or the test fails, so no
    worker outlives the test."""
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(config))
    env = dict(os.environ, OMP_NUM_THREADS="1")
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node=2",
           str(REPO / "tools" / "train.py"), "--config", str(path)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            start_new_session=True)
    try:
        out, err = proc.communicate(timeout=LIMIT_S)
    except subprocess.TimeoutExpired:
        _kill_group(proc.pid)
        out, err = proc.communicate()
        pytest.fail(f"torchrun still running after {LIMIT_S} s\nstdout:\n{out[-4000:]}\nstderr:\n{err[-4000:]}")
    finally:
        _kill_group(proc.pid)  # workers left by a launcher that exited, or by a failure above
        proc.wait()
    return subprocess.CompletedProcess(cmd, proc.returncode, out, err)


def _kill_group(pgid: int) -> None:
    """SIGKILL whatever is left of the launcher's process group."""
    try:
        os.killpg(pgid, signal.SIGKILL)
    except ProcessLookupError:
        pass


def test_two_ranks_form_one_world_and_train(sim_root_4days, tmp_path: Path) -> None:
    cfg = tiny_config_dict(sim_root_4days, tmp_path / "ddp")
    cfg["train"].update(max_epochs=1, max_minutes=30.0)  # like every CPU config: the ranks vote on the deadline
    proc = _torchrun(cfg, tmp_path)
    assert proc.returncode == 0, proc.stderr[-4000:]
    for rank in (0, 1):  # each rank joined a world of two, and a sum over it counted both
        assert f"DDP rank {rank} of 2 (gloo): all_reduce counts 2 ranks" in proc.stderr, proc.stderr[-4000:]
    assert load_checkpoint(tmp_path / "ddp" / "last.pt")["epoch"] == 1
    assert len((tmp_path / "ddp" / "log.jsonl").read_text().splitlines()) == 1  # the main rank alone logs


def test_an_error_on_one_rank_ends_both_with_that_error(sim_root_4days, tmp_path: Path) -> None:
    """Rank 0 alone writes checkpoints; ``last.pt`` is a folder, so rank 0 raises at the end of epoch 1 while rank 1
    waits for it in the next collective. Both processes end, the launcher exits non-zero, and its summary names
    rank 0's error as the root cause."""
    out = tmp_path / "ddp"
    (out / "last.pt").mkdir(parents=True)
    cfg = tiny_config_dict(sim_root_4days, out)
    cfg["train"].update(max_epochs=3, max_minutes=30.0)
    proc = _torchrun(cfg, tmp_path)
    assert proc.returncode != 0, proc.stderr[-4000:]
    assert "DDP rank 0 of 2 (gloo): all_reduce counts 2 ranks" in proc.stderr, proc.stderr[-4000:]
    assert "DDP rank 0 of 2 failed (IsADirectoryError" in proc.stderr, proc.stderr[-4000:]
    root_cause = proc.stderr[proc.stderr.rindex("Root Cause"):]
    assert re.search(r"rank\s*: 0 \(local_rank: 0\)", root_cause), root_cause
    assert "IsADirectoryError" in root_cause and "last.pt" in root_cause, root_cause

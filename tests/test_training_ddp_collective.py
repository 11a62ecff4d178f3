"""Two DDP ranks that would part ways: one rank's clock passes the ``max_minutes`` deadline first (or runs
ahead under the time-budgeted cosine lr), or one rank alone meets a non-finite loss, or one rank alone
resumes from a checkpoint.

Each scenario forks two processes (gloo, the ``init_distributed``/``cleanup_distributed`` helpers) that
train a tiny model on synthetic scenes. Both ranks must take the same decision at the same step, end with
identical parameters and exit cleanly. The ranks meet through a file store in the test's folder (no port that
another process could take between choosing and binding it); a collective that waits past ``COLLECTIVE_S``
raises in the rank with its traceback, and a rank still running at ``TIMEOUT_S`` is made to dump every thread's
stack (``faulthandler`` on SIGUSR1) before it is killed: the failure shows each rank's exit code, log and stacks.
"""

from __future__ import annotations

import faulthandler
import multiprocessing as mp
import os
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Dict, List, Optional, Tuple

import pytest
import torch
from torch.utils.data import Dataset
from torch_geometric.data import HeteroData

from descent_pyg.core.config import Config
from descent_pyg.core.keys import AGENT
from descent_pyg.training.checkpoints import save_checkpoint
from descent_pyg.training.distributed import (DistContext, any_rank, cleanup_distributed, init_distributed,
                                              same_on_all_ranks)
from descent_pyg.training.run import build_model
from descent_pyg.training.trainer import Trainer, TrainState
from scene_fixtures import random_scene

WORLD = 2
TIMEOUT_S = 240.0  # a healthy scenario takes seconds; a niced one on a 2-core machine at load 12 took minutes
COLLECTIVE_S = 120.0  # a collective waiting this long for the other rank raises (torch default: 30 min)
TRAIN_SCENES, VAL_SCENES, BATCH = 16, 4, 2
STEPS_PER_EPOCH = TRAIN_SCENES // WORLD // BATCH  # 4 steps per rank and epoch
MAX_MINUTES = 0.1  # the deadline: 6 s on each rank's clock
AIRPORTS = ["KBOS"]  # random_scene's airport (no rasters: the map term is off)


@dataclass(frozen=True)
class Scenario:
    """What each rank sees; tuples are indexed by rank.

    Attributes:
        seconds_per_read: each rank's clock reads ``seconds_per_read x scenes read so far`` (a slow disk).
        poison_read: the 1-based read (of training scenes) whose future targets become NaN on that rank.
        resume: whether that rank resumes from a checkpoint one epoch in.
    """

    seconds_per_read: Tuple[float, float] = (0.0, 0.0)
    poison_read: Tuple[Optional[int], Optional[int]] = (None, None)
    resume: Tuple[bool, bool] = (False, False)
    max_epochs: int = 1
    max_nonfinite_steps: int = 20
    lr_schedule: str = "plateau"


class ScriptedScenes(Dataset):
    """A list of scenes that counts its reads and can return one read with NaN future targets."""

    def __init__(self, scenes: List[HeteroData], poison_read: Optional[int] = None) -> None:
        self.scenes, self.poison_read, self.reads = scenes, poison_read, 0

    def __len__(self) -> int:
        return len(self.scenes)

    def __getitem__(self, idx: int) -> HeteroData:
        self.reads += 1
        scene = self.scenes[idx]
        if self.reads == self.poison_read:
            scene = scene.clone()
            scene[AGENT].fut = torch.full_like(scene[AGENT].fut, float("nan"))
        return scene


def _config(out_dir: Path, scenario: Scenario) -> Config:
    return Config.from_dict({
        "model": {"decoder": "query", "hidden_dim": 16, "num_heads": 2, "motion_layers": 1, "scene_layers": 1,
                  "decoder_depth": 1},
        "loss": {"sdf_weight": 0.0},
        "train": {"batch_size": BATCH, "lr": 1e-3, "max_epochs": scenario.max_epochs, "max_minutes": MAX_MINUTES,
                  "max_nonfinite_steps": scenario.max_nonfinite_steps, "lr_schedule": scenario.lr_schedule,
                  "out_dir": str(out_dir)},
    })


def _trainer(cfg: Config, ctx: DistContext, clock: Callable[[], float] = time.monotonic) -> Trainer:
    torch.manual_seed(0)
    return Trainer(cfg, build_model(cfg), None, AIRPORTS, Path(cfg.train.out_dir), ctx, clock=clock)


def _optimiser_steps(trainer: Trainer) -> int:
    """Optimiser steps taken so far (AdamW's per-parameter counter; skipped steps do not count)."""
    return max((int(s["step"]) for s in trainer.opt.state_dict()["state"].values()), default=0)


def _rank_main(rank: int, scenario: Scenario, scenes: Dict[str, List[HeteroData]], out: Path) -> None:
    """One rank: train the scenario, save what the test compares to ``out/rank<r>.pt`` and exit (exit code 0).

    Its stderr (Python and C++) goes to ``out/rank<r>.log``; SIGUSR1 writes every thread's stack there."""
    log_file = open(out / f"rank{rank}.log", "w", buffering=1)
    os.dup2(log_file.fileno(), 2)
    sys.stderr = log_file
    faulthandler.register(signal.SIGUSR1, file=log_file, all_threads=True)
    os.environ.update(RANK=str(rank), LOCAL_RANK=str(rank), WORLD_SIZE=str(WORLD))
    torch.set_num_threads(1)
    ctx = init_distributed(prefer_cuda=False, init_method=f"file://{out / 'store'}", timeout_s=COLLECTIVE_S)
    try:
        train = ScriptedScenes(scenes["train"], scenario.poison_read[rank])
        trainer = _trainer(_config(out / "run", scenario), ctx, lambda: train.reads * scenario.seconds_per_read[rank])
        if scenario.resume[rank]:
            trainer.resume(out / "resume.pt")
        try:
            trainer.fit(train, ScriptedScenes(scenes["val"]))
            outcome, message = "finished", ""
        except Exception as exc:  # the scenarios that must stop every rank with the same error
            outcome, message = type(exc).__name__, str(exc)
        result = {"outcome": outcome, "message": message, "steps": _optimiser_steps(trainer),
                  "epoch": trainer.state.epoch, "lr": trainer.opt.param_groups[0]["lr"],
                  "nonfinite": trainer.state.nonfinite_steps, "params": dict(trainer.model.state_dict())}
    finally:
        cleanup_distributed(ctx)
    torch.save(result, out / f"rank{rank}.pt")
    log_file.flush()
    # Leave at once: on a 2-core machine at load 12, ranks that had written their result and left the process group
    # were caught alive 40-90 s later, in the teardown after this function returned (freeing the trainer, its DDP
    # wrapper and the gloo group in a forked copy of the test process). Process exit is what the torchrun tests
    # cover; this test is about the ranks' decisions.
    os._exit(0)


def _report(procs: List, out: Path) -> str:
    """Each rank's exit code and the end of its log (with the stacks of a rank that was made to dump them)."""
    parts = []
    for r, p in enumerate(procs):
        log = out / f"rank{r}.log"
        text = log.read_text(errors="replace")[-6000:] if log.is_file() else "(no log)"
        parts.append(f"--- rank {r}: exit code {p.exitcode}\n{text}")
    return "\n".join(parts)


def _run_two_ranks(scenario: Scenario, scenes: Dict[str, List[HeteroData]], out: Path) -> List[dict]:
    """Fork both ranks (cheap: no re-import), wait at most ``TIMEOUT_S``, return each rank's result."""
    fork = mp.get_context("fork")
    procs = [fork.Process(target=_rank_main, args=(r, scenario, scenes, out)) for r in range(WORLD)]
    hung: List[int] = []
    try:
        for p in procs:
            p.start()
        end = time.monotonic() + TIMEOUT_S
        for p in procs:
            p.join(max(0.0, end - time.monotonic()))
        hung = [r for r, p in enumerate(procs) if p.is_alive()]
        for r in hung:
            os.kill(procs[r].pid, signal.SIGUSR1)  # faulthandler: every thread's stack into rank<r>.log
        if hung:
            time.sleep(2.0)
    finally:
        for p in procs:
            if p.is_alive():
                p.kill()
            if p.pid is not None:
                p.join()
    assert not hung, (f"ranks {hung} still running after {TIMEOUT_S:.0f} s: their collective calls did not pair up\n"
                      f"{_report(procs, out)}")
    assert [p.exitcode for p in procs] == [0] * WORLD, f"a rank failed\n{_report(procs, out)}"
    return [torch.load(out / f"rank{r}.pt") for r in range(WORLD)]


def _assert_ranks_agree(results: List[dict]) -> None:
    first, other = results
    for key in ("outcome", "steps", "epoch", "nonfinite"):
        assert first[key] == other[key], (key, first[key], other[key])
    assert first["params"].keys() == other["params"].keys()
    assert all(torch.equal(first["params"][k], other["params"][k]) for k in first["params"])


@pytest.fixture(scope="module")
def scenes() -> Dict[str, List[HeteroData]]:
    make = [random_scene(2 + i % 4, 12, seed=i) for i in range(TRAIN_SCENES + VAL_SCENES)]
    return {"train": make[:TRAIN_SCENES], "val": make[TRAIN_SCENES:]}


def test_deadline_reached_on_one_rank_first_stops_both_mid_epoch(scenes, tmp_path: Path) -> None:
    # Rank 0's clock gains 2 s per scene read: past the 6 s deadline during its second batch of four.
    # Rank 1's clock stands still: alone, it would train both epochs in full.
    results = _run_two_ranks(Scenario(seconds_per_read=(2.0, 0.0), max_epochs=2), scenes, tmp_path)
    _assert_ranks_agree(results)
    assert results[0]["outcome"] == "finished" and results[0]["epoch"] == 1
    assert 0 < results[0]["steps"] < STEPS_PER_EPOCH


def test_cosine_lr_follows_the_rank_whose_clock_runs_ahead(scenes, tmp_path: Path) -> None:
    # Rank 0's clock gains 0.5 s per read (8 reads per epoch: 4 s of the 6 s budget), rank 1's stands still.
    # Each step's lr comes from the larger budget share, so both ranks step with the same lr and stay equal.
    results = _run_two_ranks(Scenario(seconds_per_read=(0.5, 0.0), max_epochs=4, lr_schedule="cosine"), scenes,
                             tmp_path)
    _assert_ranks_agree(results)
    assert results[0]["lr"] == results[1]["lr"] < 0.5e-3  # past the middle of the budget: the time share ruled


@pytest.mark.parametrize("limit, outcome, steps", [(5, "finished", STEPS_PER_EPOCH - 1), (0, "TrainingDiverged", 1)])
def test_nonfinite_loss_on_one_rank_is_skipped_by_both(scenes, tmp_path: Path, limit: int, outcome: str,
                                                       steps: int) -> None:
    # Rank 1's third read (the first scene of its second batch) has NaN targets; rank 0's data is clean.
    results = _run_two_ranks(Scenario(poison_read=(None, 3), max_nonfinite_steps=limit), scenes, tmp_path)
    _assert_ranks_agree(results)
    assert results[0]["outcome"] == outcome
    assert results[0]["nonfinite"] == 1 and results[0]["steps"] == steps


def test_ranks_resumed_from_different_states_stop_together(scenes, tmp_path: Path) -> None:
    cfg = _config(tmp_path / "run", Scenario())
    solo = _trainer(cfg, DistContext())
    solo.state = TrainState(epoch=1)
    save_checkpoint(tmp_path / "resume.pt", solo.checkpoint_state({}))
    results = _run_two_ranks(Scenario(resume=(False, True), max_epochs=2), scenes, tmp_path)
    assert [r["outcome"] for r in results] == ["RuntimeError"] * WORLD
    for rank, r in enumerate(results):  # the check at the start of fit, not any other failure
        assert r["message"].startswith(f"DDP ranks start from different training states (rank {rank}: "), r["message"]
    assert [r["steps"] for r in results] == [0] * WORLD


def test_single_process_votes_communicate_nothing() -> None:
    assert not torch.distributed.is_initialized()
    assert any_rank([True, False], DistContext()) == [True, False]
    assert same_on_all_ranks([1.0, 2.0], DistContext())

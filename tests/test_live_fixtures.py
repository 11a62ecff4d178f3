"""Shared fixtures of the live tests: a one-hour simulated KMDW root and an untrained checkpoint of the
current architecture (the live path must take any checkpoint ``model_from_checkpoint`` accepts)."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from descent_pyg.core.config import Config
from descent_pyg.training.checkpoints import save_checkpoint
from descent_pyg.training.run import build_model

TINY = {"data": {"airports": ["KMDW"]}, "model": {"hidden_dim": 16, "num_heads": 2, "motion_layers": 1, "scene_layers": 1,
                                                  "decoder_depth": 1},
        "sampler": {"forward_depth": {"taxiway": 4, "runway": 4, "hold_line": 4}, "backward_depth": 1}}


@pytest.fixture(scope="session")
def live_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from descent_pyg.sim.simulate import simulate

    root = tmp_path_factory.mktemp("live_sim")
    simulate(["KMDW"], hours=1, days=1, start_date="2023-01-01", seed=2, out_root=root)
    return root


@pytest.fixture(scope="session")
def live_ckpt(tmp_path_factory: pytest.TempPathFactory, live_root: Path) -> Path:
    cfg = Config.from_dict({**TINY, "data": {**TINY["data"], "data_root": str(live_root)}})
    path = tmp_path_factory.mktemp("live_ckpt") / "untrained.pt"
    # Seeded, so that the weights do not depend on which tests ran before in this worker: an untrained model's
    # near-uniform scores leave near-ties in the discrete mode selection, which the float rounding of another
    # batch composition can flip (1 agent-tick of 758 in 150 s of KMDW for 2 of 7 initial seeds tried; a trained
    # checkpoint: none, every mode within 0.3 mm), and batched ticks are compared with single ones.
    with torch.random.fork_rng():
        torch.manual_seed(1)
        model = build_model(cfg)
    save_checkpoint(path, {"model": model.state_dict(), "config": cfg.to_dict(), "epoch": 0, "metrics": {}})
    return path


def csv_head(root: Path, frames: int) -> str:
    """The header and the rows of the first ``frames`` Frame values of the root's first CSV."""
    path = sorted((root / "raw_trajectories" / "kmdw").glob("*.csv"))[0]
    lines = path.read_text().splitlines()
    return "\n".join([lines[0]] + [ln for ln in lines[1:] if int(ln.split(",", 1)[0]) < frames]) + "\n"

"""Repeating the training scenes that turn at runway speed (train.runway_turn_repeat), on real simulated scenes."""

import numpy as np
import pytest
import torch

from descent_pyg.core.config import Config
from descent_pyg.core.errors import DescentInputError
from descent_pyg.core.keys import AGENT
from descent_pyg.data.dataset import AmeliaSceneDataset
from descent_pyg.metrics import MANOEUVRES, classify_manoeuvre
from descent_pyg.training.rebalance import RUNWAY_SPEED_MPS, repeat_runway_turns, runway_turn_flags


@pytest.fixture(scope="module")
def train_ds(sim_root_4days):
    cfg = Config.from_dict({"data": {"data_root": str(sim_root_4days), "airports": ["KMDW"], "scene_stride": 4}})
    return AmeliaSceneDataset(cfg, "train")


def _built_flag(item) -> bool:
    """The same rule, from the built scene graph (what training and evaluation see)."""
    a = item[AGENT]
    f = a.focal
    gt, mask, speed = a.fut[f], a.fut_mask[f], a.hist[f][:, -1, 3]
    turns = classify_manoeuvre(gt, mask, speed) == MANOEUVRES.index("turning")
    step = (gt[:, 1:, :2] - gt[:, :-1, :2]).norm(dim=-1).masked_fill(~(mask[:, 1:] & mask[:, :-1]), 0.0)
    return bool(turns & ((speed >= RUNWAY_SPEED_MPS) | (step.max(-1).values > RUNWAY_SPEED_MPS)))


def test_runway_turn_flags_match_the_built_scenes(train_ds):
    flags = runway_turn_flags(train_ds)
    assert flags.shape == (len(train_ds),) and flags.dtype == bool
    assert 0 < flags.sum() < 0.2 * len(flags)  # rare, but present in four simulated hours
    rng = np.random.default_rng(0)
    check = np.concatenate([np.flatnonzero(flags), rng.choice(np.flatnonzero(~flags), 20, replace=False)])
    assert [_built_flag(train_ds[int(i)]) for i in check] == flags[check].tolist()


def test_repeat_lists_each_runway_turn_repeat_times(train_ds):
    flags = runway_turn_flags(train_ds)
    assert repeat_runway_turns(train_ds, 1) is train_ds
    rep = repeat_runway_turns(train_ds, 3)
    assert len(rep) == len(train_ds) + 2 * int(flags.sum())
    first = int(np.flatnonzero(flags)[0])
    positions = [j for j in range(len(rep)) if int(rep.indices()[j]) == first]
    assert len(positions) == 3
    a, b = rep[positions[0]], rep[positions[-1]]
    assert torch.equal(a[AGENT].fut, b[AGENT].fut) and torch.equal(a[AGENT].fut, train_ds[first][AGENT].fut)
    batch = rep.__getitems__(positions)  # the loader's bulk path gives the same scene at each position
    assert all(torch.equal(x[AGENT].fut, a[AGENT].fut) for x in batch)


def test_repeat_below_one_is_refused(train_ds):
    with pytest.raises(DescentInputError, match="runway_turn_repeat"):
        repeat_runway_turns(train_ds, 0)
    with pytest.raises(DescentInputError, match="runway_turn_repeat"):
        Config.from_dict({"train": {"runway_turn_repeat": 0}}, source="bad.yaml")

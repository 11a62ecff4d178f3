"""Training scenes whose focal agent turns at runway speed, seen more than once per epoch
(``train.runway_turn_repeat``).

With random focal agents, few training scenes turn onto or off a runway: on the development data the 3384
training scenes hold 46 turning take-offs and 84 turning landing rolls among 1327 turning scenes
(BENCHMARKS.md, issue 13 "Round 13"), and those are the turns the model misses most. Training on the critical
agents instead gave more of them but changed every other scene too. Repeating these scenes keeps the random
agents and gives the rare manoeuvre more weight, as repeat-factor sampling does for rare classes (Gupta et al.,
LVIS, 2019). A scene turns by the evaluation's own rule (:func:`~descent_pyg.metrics.manoeuvre.classify_manoeuvre`:
the ground truth ends more than 50 m to the side of the heading line); it is at runway speed when the focal
agent moves faster than ``RUNWAY_SPEED_MPS`` at the last history step or between two valid future steps
(1 Hz). Both are computed from the focal agent's rows only, without building the scene graph.
"""

from __future__ import annotations

import logging

import numpy as np
import torch

from descent_pyg.core.errors import DescentInputError
from descent_pyg.data.dataset import AmeliaSceneDataset
from descent_pyg.data.heterograph import agent_tensors
from descent_pyg.metrics.manoeuvre import MANOEUVRES, classify_manoeuvre

log = logging.getLogger(__name__)
TURNING = MANOEUVRES.index("turning")
RUNWAY_SPEED_MPS = 30.0  # faster than any taxiing in the simulator (taxi speeds stay below ~15 m/s)


def runway_turn_flags(ds: AmeliaSceneDataset) -> np.ndarray:
    """Whether each scene's focal agent turns at runway speed (module docstring), in dataset order.

    Shapes:
        -> ``[len(ds)]`` bool.
    """
    flags = []
    for part in ds.parts:
        hist, fut, mask = [], [], []
        for sid, focal in zip(part.scenes, part.focal):
            scene = part.index.scene(int(sid))
            rows = slice(int(focal), int(focal) + 1)
            agent = agent_tensors(scene.seq[rows], scene.mask[rows], scene.agent_types[rows], ds.cfg.scenes)
            hist.append(agent["hist"][0, -1, 3])
            fut.append(agent["fut"][0])
            mask.append(agent["fut_mask"][0])
        if not hist:
            continue
        gt, valid = torch.from_numpy(np.stack(fut)), torch.from_numpy(np.stack(mask))  # [S, F, 3], [S, F]
        speed = torch.from_numpy(np.asarray(hist, dtype=np.float32))  # [S]
        step = (gt[:, 1:, :2] - gt[:, :-1, :2]).norm(dim=-1).masked_fill(~(valid[:, 1:] & valid[:, :-1]), 0.0)
        fast = (speed >= RUNWAY_SPEED_MPS) | (step.max(-1).values > RUNWAY_SPEED_MPS)
        flags.append(((classify_manoeuvre(gt, valid, speed) == TURNING) & fast).numpy())
    return np.concatenate(flags) if flags else np.zeros(0, dtype=bool)


def repeat_runway_turns(ds: AmeliaSceneDataset, repeat: int) -> AmeliaSceneDataset:
    """``ds`` with every scene that turns at runway speed listed ``repeat`` times (the others once); ``ds``
    itself for 1.

    The repeats are positions of the same scene, so a scene cache holds each one once per position.
    """
    if repeat < 1:
        raise DescentInputError(f"must be >= 1, got {repeat}", field="train.runway_turn_repeat")
    if repeat == 1:
        return ds
    turns = runway_turn_flags(ds)
    index = np.repeat(np.arange(len(ds)), np.where(turns, repeat, 1))
    log.info("train.runway_turn_repeat %d: %d of %d training scenes turn at runway speed; %d scenes per epoch",
             repeat, int(turns.sum()), len(ds), len(index))
    return ds.index_select(torch.from_numpy(index))

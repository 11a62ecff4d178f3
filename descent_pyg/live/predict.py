"""One live tick: window -> heterographs -> any predictor -> world-frame modes of every agent.

A predictor is what :mod:`descent_pyg.training.evaluate` scores: ``batch -> {"loc" [B, k, F, 3] (focal
frame), "logits" [B, k], "focal_pos" [B, 2], "focal_yaw" [B], optional "var"}``, so a DESCENT checkpoint
of any architecture and the constant-velocity baseline go through the same code.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Callable, Dict, List, Mapping, Optional, Sequence

import numpy as np
import torch
from torch_geometric.data import Batch

from descent_pyg.core import keys as K
from descent_pyg.core.geometry import to_world
from descent_pyg.live.scenes import LiveScenes
from descent_pyg.live.tracks import Window
from descent_pyg.maps.airfield import Airfield
from descent_pyg.sampling.segment_arrays import segment_arrays

Predictor = Callable[[object], Dict[str, torch.Tensor]]
# The entries of a predictor's output that a tick's prediction is made of, one row per focal agent.
PER_FOCAL = ("loc", "logits", "focal_pos", "focal_yaw")


@dataclass
class TickPrediction:
    """Predicted modes of the focal agents of one tick.

    Shapes:
        agent_ids, type_codes ``[B]``; pos ``[B, 2]`` (m, x north / y east, now); modes ``[B, k, F, 2]``
        world metres at seconds ``t+1 .. t+F``; probs ``[B, k]`` (sum to 1); alt_ft, speed_mps ``[B]`` now;
        prev ``[B, 2]`` position one second before ``t`` (m); age_s ``[B]`` data age (s since the agent's newest
        report); stale ``[B]`` age beyond the stale limit.
    """

    t: int
    agent_ids: np.ndarray
    type_codes: np.ndarray
    pos: np.ndarray
    modes: np.ndarray
    probs: np.ndarray
    alt_ft: np.ndarray
    speed_mps: np.ndarray
    prev: np.ndarray
    age_s: Optional[np.ndarray] = None
    stale: Optional[np.ndarray] = None

    def __post_init__(self) -> None:
        if self.age_s is None:
            self.age_s = np.zeros(len(self.agent_ids))
        if self.stale is None:
            self.stale = np.zeros(len(self.agent_ids), dtype=bool)

    @property
    def num_agents(self) -> int:
        return int(len(self.agent_ids))

    def subset(self, keep: np.ndarray) -> "TickPrediction":
        """The prediction of the agents where ``keep [B]`` is True."""
        return TickPrediction(self.t, *(getattr(self, f.name)[keep] for f in fields(self)[1:]))


def empty_prediction(t: int, fut_len: int) -> TickPrediction:
    return TickPrediction(t, np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 2)), np.zeros((0, 1, fut_len, 2)),
                          np.zeros((0, 1)), np.zeros(0), np.zeros(0), np.zeros((0, 2)))


def to_prediction(out: Mapping[str, torch.Tensor], win: Window, rows: np.ndarray, z_bounds: tuple) -> TickPrediction:
    """World-frame modes from a predictor's focal-frame output."""
    loc = out["loc"][..., :2].detach().double().numpy()  # [B, k, F, 2]
    pos = out["focal_pos"].detach().double().numpy()
    yaw = out["focal_yaw"].detach().double().numpy()
    b, k, f, _ = loc.shape
    world = to_world(loc.reshape(b, k * f, 2), pos, yaw).reshape(b, k, f, 2)
    probs = torch.softmax(out["logits"].detach().double(), -1).numpy()
    last = win.seq[rows, -1]  # [B, 9]
    alt = last[:, K.SEQ_Z] * (z_bounds[1] - z_bounds[0]) + z_bounds[0]
    prev_km = win.seq[rows, -2][:, [K.SEQ_X, K.SEQ_Y]]
    prev = np.where(np.isfinite(prev_km), prev_km * 1000.0, pos)
    return TickPrediction(win.t, win.agent_ids[rows], win.type_codes[rows], pos, world, probs, alt,
                          last[:, K.SEQ_SPEED] * K.KNOTS_TO_MPS, prev, win.age_s[rows], win.stale[rows])


class StaticMapModel(torch.nn.Module):
    """A DESCENT model whose segment tokens are encoded once for the whole airfield.

    A segment's token depends only on its points in its own frame and the weights, both fixed during a
    live session, so every segment of the map is encoded at start-up and each tick's batch carries its
    segments' rows (``data['segment'].token``), which the network reads instead of running its segment
    encoder on every scene's context again (the same tokens).

    Args:
        model: a DESCENT network in evaluation mode.
        airfield: the session's airfield (its segment table is the one ``global_id`` indexes).
    """

    def __init__(self, model: torch.nn.Module, airfield: Airfield) -> None:
        super().__init__()
        self.model = model
        points = torch.from_numpy(segment_arrays(airfield.segments).points)  # [S_all, P, 2]
        with torch.no_grad():
            self.register_buffer("tokens", model.segments(points), persistent=False)  # [S_all, D]

    def forward(self, data: object) -> Dict[str, torch.Tensor]:
        seg = data[K.SEGMENT]
        seg.token = self.tokens[seg.global_id]
        return self.model(data)


class TickRunner:
    """Builds a tick's heterographs once and runs one or more predictors on them (where every predictor is
    ``focal_only``, the focal agents' nodes alone: :meth:`~descent_pyg.live.scenes.LiveScenes.focal_agents`).

    Args:
        scenes: the live scene builder.
        predictors: ``{name: predictor}``.
        z_bounds: altitude normalisation ``(min, max)`` ft.
    """

    def __init__(self, scenes: LiveScenes, predictors: Mapping[str, Predictor], z_bounds: tuple) -> None:
        self.scenes, self.predictors, self.z_bounds = scenes, dict(predictors), z_bounds
        # Every predictor reads only the focal agents' own histories: no scene heterographs are built.
        self.focal_only = bool(self.predictors) and all(getattr(p, "focal_only", False) for p in self.predictors.values())

    def run(self, win: Window) -> Dict[str, TickPrediction]:
        """Every predictor's prediction of one tick."""
        return self.run_many([win])[0]

    @torch.no_grad()
    def run_many(self, wins: Sequence[Window]) -> List[Dict[str, TickPrediction]]:
        """The predictions of several ticks, from one batch of all their heterographs per predictor.

        Each scene is its own graph in the batch (no message crosses scenes), so a tick's predictions do not
        depend on which ticks share its batch; only the float summation order inside the batched matrix
        products may differ (``tests/test_live_batched_ticks.py`` bounds it and checks that the alerts agree).
        """
        fut = self.scenes.cfg.scenes.fut_len
        rows = [self.scenes.focal_rows(w) for w in wins]
        outs = {}
        if any(len(r) for r in rows):
            batch = (self.scenes.focal_agents(wins, rows) if self.focal_only else
                     Batch.from_data_list([it for w, r in zip(wins, rows) if len(r) for it in self.scenes.items(w, r)]))
            outs = {name: p(batch) for name, p in self.predictors.items()}
        preds: List[Dict[str, TickPrediction]] = []
        start = 0
        for w, r in zip(wins, rows):
            if len(r) == 0:
                preds.append({name: empty_prediction(w.t, fut) for name in self.predictors})
                continue
            part = slice(start, start + len(r))
            preds.append({name: to_prediction(_rows(out, part), w, r, self.z_bounds) for name, out in outs.items()})
            start += len(r)
        return preds


def _rows(out: Mapping[str, torch.Tensor], part: slice) -> Dict[str, torch.Tensor]:
    """The focal rows ``part`` of the entries :func:`to_prediction` reads (all ``[B, ...]``)."""
    return {key: out[key][part] for key in PER_FOCAL}

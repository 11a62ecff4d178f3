"""Live windows -> scene heterographs through the training code path (:func:`~descent_pyg.data.dataset.build_items`).

A live tick is presented to :func:`build_items` as an index of its scenes (:class:`LiveIndex`; one scene
shared by every focal agent, or one per focal agent holding its nearest agents): a scene's future half is
absent (NaN, mask False), everything else (agent tensors, current-segment association,
the configured context sampler / PRS, the heterograph) is the training and evaluation code itself, so
any field added there appears here too.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from types import SimpleNamespace
from typing import List, Sequence

import numpy as np
from torch_geometric.data import HeteroData

from descent_pyg.core import keys as K
from descent_pyg.core.config import Config
from descent_pyg.data.dataset import AirportScenes, build_items
from descent_pyg.data.heterograph import to_heterodata
from descent_pyg.data.scene_arrays import SceneArrays, agent_tensors
from descent_pyg.data.scene_index import Scene
from descent_pyg.live.tracks import Window
from descent_pyg.maps.airfield import Airfield
from descent_pyg.sampling.samplers import build_sampler


class LiveIndex:
    """A :class:`~descent_pyg.data.scene_index.SceneIndex` stand-in holding a tick's scenes (ids ``0..n-1``).

    Args:
        scenes: the tick's scenes (each ``seq [N, H+F, 9]``, future NaN).
        frames: ``[H+F]`` the seconds of the window (the tick at position ``H-1``).
    """

    def __init__(self, scenes: Sequence[Scene], frames: np.ndarray) -> None:
        self._scenes = list(scenes)
        self._track = SimpleNamespace(frames=frames)
        self.scene_file = np.zeros(len(self._scenes), dtype=np.int64)

    def scene(self, i: int) -> Scene:
        return self._scenes[i]

    def track(self, file_idx: int) -> SimpleNamespace:
        return self._track


def window_scene(win: Window, icao: str, fut_len: int) -> Scene:
    """The scene of a live window: history from the tracks, future absent.

    Shapes:
        ``win.seq [N, H, 9]`` -> ``Scene.seq [N, H+F, 9]``.
    """
    n, h, d = win.seq.shape
    seq = np.concatenate([win.seq, np.full((n, fut_len, d), np.nan)], axis=1)
    mask = np.concatenate([win.org, np.zeros((n, fut_len), dtype=bool)], axis=1)
    return Scene(seq=seq, mask=mask, valid=np.ones(n, dtype=bool), agent_ids=win.agent_ids.copy(),
                 agent_types=win.type_codes.copy(), scores=np.zeros((n, 3)), scene_scores={},
                 file=Path(f"live_{icao.lower()}"), icao=icao, start_frame=int(win.t - h + 1), start=0,
                 unix_epoch=int(win.t - h + 1))


def focal_ready(win: Window, min_points: int) -> np.ndarray:
    """Rows of the agents present at the tick with at least ``min_points`` original reports in the history or in
    the tracks' look-back before it (a feed reporting every 10 s has one report per 10 s of history), or whose
    newest ADS-B report gave position and velocity (its state is known from that report alone)."""
    if win.num_agents == 0:
        return np.zeros(0, dtype=np.int64)
    enough = np.maximum(win.org.sum(1), win.reports) >= min_points
    return np.flatnonzero(win.present[:, -1] & (enough | win.velocity))


def nearest_context(pos: np.ndarray, focal: int, max_agents: int) -> np.ndarray:
    """Rows of the ``max_agents`` agents nearest to agent ``focal`` (itself included), in row order; every row
    when ``max_agents`` is 0 or covers them all. ``pos [N, 2]`` (any length unit) -> ``[min(N, max_agents)]``."""
    n = len(pos)
    if max_agents <= 0 or n <= max_agents:
        return np.arange(n)
    d = np.linalg.norm(pos - pos[focal], axis=-1)
    d[focal] = -1.0  # the focal agent first, whatever its neighbours' ties
    return np.sort(np.argsort(d, kind="stable")[:max_agents])


class LiveScenes:
    """Builds every focal agent's heterograph of a live tick.

    Each focal agent's scene holds the agents present at the tick, at most ``context_agents`` of them (the
    nearest, the focal agent included; 0: all). Training scenes are recorded windows of a few agents
    (simulated KMDW: median 5, 99th percentile 17), while a busy live second holds 40 or more; the bound
    keeps a live scene in the range the model was trained on and the tick's cost linear in the number of
    agents instead of quadratic (each of ``N`` scenes would otherwise hold all ``N`` agents and their pairs).

    Args:
        icao: the airport.
        airfield: its airfield (the one the checkpoint's config loads).
        cfg: the checkpoint's configuration (``scenes``, ``sampler``).
        context_agents: most agents per scene (0: every present agent).
    """

    def __init__(self, icao: str, airfield: Airfield, cfg: Config, context_agents: int = 0) -> None:
        if context_agents < 0:
            raise ValueError(f"context_agents must be >= 0, got {context_agents}")
        self.cfg, self.context_agents = cfg, int(context_agents)
        self.part = AirportScenes(icao, airfield, build_sampler(airfield, cfg.sampler), None,
                                  np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64))

    def focal_rows(self, win: Window) -> np.ndarray:
        """Agents to predict (:func:`focal_ready`)."""
        return focal_ready(win, self.cfg.scenes.min_valid_points)

    def items(self, win: Window, focals: Sequence[int]) -> List[HeteroData]:
        """One heterograph per focal row of ``win`` (its context: the present agents, see the class docstring)."""
        keep = np.flatnonzero(win.present[:, -1])
        rows = np.searchsorted(keep, np.asarray(focals, dtype=np.int64))
        h, f = self.cfg.scenes.hist_len, self.cfg.scenes.fut_len
        sub = self._subwindow(win, keep)
        if self.context_agents <= 0 or len(keep) <= self.context_agents:
            scenes, sids, focal_rows = [window_scene(sub, self.part.icao, f)], [0] * len(rows), rows.tolist()
        else:
            pos = sub.seq[:, -1][:, [K.SEQ_X, K.SEQ_Y]].astype(np.float64)  # km; only the order matters
            scenes, focal_rows = [], []
            for r in rows:
                ctx = nearest_context(pos, int(r), self.context_agents)
                scenes.append(window_scene(self._subwindow(sub, ctx), self.part.icao, f))
                focal_rows.append(int(np.searchsorted(ctx, r)))
            sids = list(range(len(rows)))
        frames = np.arange(win.t - h + 1, win.t + f + 1)
        part = dataclasses.replace(self.part, index=LiveIndex(scenes, frames))
        return build_items(part, sids, focal_rows, self.cfg)

    def focal_agents(self, wins: Sequence[Window], focals: Sequence[Sequence[int]]) -> HeteroData:
        """The focal agents of several ticks as one graph of agent nodes alone, every one focal: what a predictor
        reading only each focal agent's own history needs (``focal_only``, e.g. constant velocity), without the
        scenes' context, map sampling and routes.

        :func:`~descent_pyg.data.scene_arrays.agent_tensors` works row by row, so each node's attributes equal the
        focal agent's in its heterograph of :meth:`items`. Nodes in tick order, then ``focals`` order.
        """
        f = self.cfg.scenes.fut_len
        scenes = [window_scene(w.rows(np.asarray(r, dtype=np.int64)), self.part.icao, f) for w, r in zip(wins, focals)]
        agents = agent_tensors(np.concatenate([sc.seq for sc in scenes]), np.concatenate([sc.mask for sc in scenes]),
                               np.concatenate([sc.agent_types for sc in scenes]), self.cfg.scenes)
        n = len(agents["pos"])
        return to_heterodata(SceneArrays({K.AGENT: {**agents, "focal": np.ones(n, dtype=bool), "num_nodes": n}}, {}))

    @staticmethod
    def _subwindow(win: Window, rows: np.ndarray) -> Window:
        return win.rows(rows)

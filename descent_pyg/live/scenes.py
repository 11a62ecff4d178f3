"""Live windows -> scene heterographs through the training code path (:func:`~descent_pyg.data.dataset.build_items`).

A live tick is presented to :func:`build_items` as a one-scene index (:class:`LiveIndex`): the scene's
future half is absent (NaN, mask False), everything else (agent tensors, current-segment association,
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

from descent_pyg.core.config import Config
from descent_pyg.data.dataset import AirportScenes, build_items
from descent_pyg.data.scene_index import Scene
from descent_pyg.live.tracks import Window
from descent_pyg.maps.airfield import Airfield
from descent_pyg.sampling.samplers import build_sampler


class LiveIndex:
    """A :class:`~descent_pyg.data.scene_index.SceneIndex` stand-in holding one scene (id 0).

    Args:
        scene: the tick's scene (``seq [N, H+F, 9]``, future NaN).
        frames: ``[H+F]`` the seconds of the window (the tick at position ``H-1``).
    """

    def __init__(self, scene: Scene, frames: np.ndarray) -> None:
        self._scene = scene
        self._track = SimpleNamespace(frames=frames)
        self.scene_file = np.zeros(1, dtype=np.int64)

    def scene(self, i: int) -> Scene:
        return self._scene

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


class LiveScenes:
    """Builds every focal agent's heterograph of a live tick.

    Args:
        icao: the airport.
        airfield: its airfield (the one the checkpoint's config loads).
        cfg: the checkpoint's configuration (``scenes``, ``sampler``).
    """

    def __init__(self, icao: str, airfield: Airfield, cfg: Config) -> None:
        self.cfg = cfg
        self.part = AirportScenes(icao, airfield, build_sampler(airfield, cfg.sampler), None,
                                  np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64))

    def focal_rows(self, win: Window) -> np.ndarray:
        """Agents to predict: present at the tick with at least ``min_valid_points`` original history points."""
        if win.num_agents == 0:
            return np.zeros(0, dtype=np.int64)
        ok = win.present[:, -1] & (win.org.sum(1) >= self.cfg.scenes.min_valid_points)
        return np.flatnonzero(ok)

    def items(self, win: Window, focals: Sequence[int]) -> List[HeteroData]:
        """One heterograph per focal row of ``win`` (all present agents are context)."""
        keep = np.flatnonzero(win.present[:, -1])
        sub = Window(win.t, win.agent_ids[keep], win.type_codes[keep], win.seq[keep], win.org[keep], win.present[keep])
        rows = np.searchsorted(keep, np.asarray(focals, dtype=np.int64))
        h, f = self.cfg.scenes.hist_len, self.cfg.scenes.fut_len
        scene = window_scene(sub, self.part.icao, f)
        frames = np.arange(win.t - h + 1, win.t + f + 1)
        part = dataclasses.replace(self.part, index=LiveIndex(scene, frames))
        return build_items(part, [0] * len(rows), rows.tolist(), self.cfg)

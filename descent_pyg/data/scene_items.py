"""The scenes of one airport as numpy scene arrays: the per-item work of the dataset, without torch.

:func:`build_scene_items` turns scene ids and focal rows into :class:`~descent_pyg.data.scene_arrays.SceneArrays`
(agents, current segments, the sampler's context, the focal agent's candidate routes); the PyG dataset
(:mod:`descent_pyg.data.dataset`), the live path and ``descent inspect`` all build their scenes here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import List, Optional, Sequence

import numpy as np

from descent_pyg.core.config import Config
from descent_pyg.data.scene_arrays import SceneArrays, agent_tensors, build_scene_arrays
from descent_pyg.data.scene_index import SceneIndex
from descent_pyg.maps.airfield import Airfield
from descent_pyg.sampling.association import current_segments
from descent_pyg.sampling.routes import candidate_routes, route_table
from descent_pyg.sampling.samplers import ContextSampler


@dataclass
class AirportScenes:
    """Everything needed to build one airport's samples."""

    icao: str
    airfield: Airfield
    sampler: ContextSampler
    index: SceneIndex
    scenes: np.ndarray  # [S'] scene ids of this split
    focal: np.ndarray   # [S'] focal agent position within each scene


def build_scene_items(part: AirportScenes, sids: Sequence[int], focals: Sequence[int], cfg: Config,
                sampler: Optional[ContextSampler] = None) -> List[SceneArrays]:
    """The scene arrays of several scenes of one airport, scene ``sids[i]`` with agent row ``focals[i]`` focal.

    Args:
        part: The airport's scenes (index, airfield, sampler).
        sids: Scene ids in ``part.index``.
        focals: Row of the focal agent within each scene.
        cfg: The configuration (``scenes``, ``sampler``, ``routes``, ``model.decoder``).
        sampler: Overrides ``part.sampler`` (e.g. to compare samplers on one scene).

    The agents of all scenes go through :func:`agent_tensors` (row-wise) and
    :func:`current_segments` (grouped by scene) in one call each; every item equals the one built
    alone.
    """
    scenes, metas = [], []
    for sid, focal in zip(sids, focals):  # the metadata is read while the scene's track file is cached
        scene = part.index.scene(int(sid))
        frames = part.index.track(int(part.index.scene_file[sid])).frames
        scenes.append(scene)
        metas.append({"airport": part.icao, "file": scene.file.name,
                      "frame": int(frames[scene.start + cfg.scenes.hist_len - 1]),
                      "agent_id": int(scene.agent_ids[focal])})
    if not scenes:
        return []
    ptr = np.cumsum([0] + [sc.num_agents for sc in scenes])
    agents_all = agent_tensors(np.concatenate([sc.seq for sc in scenes]), np.concatenate([sc.mask for sc in scenes]),
                               np.concatenate([sc.agent_types for sc in scenes]), cfg.scenes)
    pos_all, yaw_all = agents_all["pos"].astype(np.float64), agents_all["yaw"].astype(np.float64)
    groups = np.repeat(np.arange(len(scenes)), np.diff(ptr))
    cur_all = current_segments(part.airfield.segments, pos_all, yaw_all, cfg.sampler, groups=groups)
    items = []
    for i, (focal, meta) in enumerate(zip(focals, metas)):
        rows = slice(int(ptr[i]), int(ptr[i + 1]))
        agents = {name: value[rows] for name, value in agents_all.items()}
        cur = cur_all[rows]
        seg_ids = (sampler or part.sampler).sample(pos_all[rows], yaw_all[rows], int(focal), cur=cur)
        routes = focal_routes(part, agents, int(focal), int(cur[focal]), cfg)
        items.append(build_scene_arrays(agents, int(focal), seg_ids, cur, part.airfield.segments, cfg.scenes, meta,
                                       routes))
    return items


PUSHBACK_MIN_M = 3.0  # net motion against the nose over the history that counts as a pushback
MOVING_MPS = 0.5  # ... while the reported speed reached this (position noise alone does not count)


def pushed_back(hist: np.ndarray, hist_mask: np.ndarray) -> bool:
    """Has the agent moved backwards over its history (a pushback): its first valid position lies more than
    ``PUSHBACK_MIN_M`` ahead of its current one along its current heading, and its reported speed reached
    ``MOVING_MPS``? ``hist [H, D]`` (columns as :func:`~descent_pyg.data.scene_arrays.agent_tensors`), ``hist_mask [H]``."""
    valid = np.flatnonzero(hist_mask)
    if len(valid) < 2:
        return False
    return bool(hist[valid[0], 0] > PUSHBACK_MIN_M and hist[valid, 3].max() >= MOVING_MPS)


def focal_routes(part: AirportScenes, agents: dict, focal: int, cur: int, cfg: Config) -> Optional[tuple]:
    """Candidate routes of the focal agent (:func:`~descent_pyg.sampling.routes.candidate_routes`) for the
    route decoder; ``None`` for the other decoders."""
    if cfg.model.decoder != "route":
        return None
    speed = float(agents["hist"][focal, -1, 3]) if agents["hist_mask"][focal, -1] else 0.0
    pos, yaw = agents["pos"][focal].astype(np.float64), float(agents["yaw"][focal])
    behind = None
    if cfg.routes.reverse_routes > 0 and speed < cfg.routes.reverse_speed_mps and pushed_back(agents["hist"][focal],
                                                                                             agents["hist_mask"][focal]):
        behind = int(current_segments(part.airfield.segments, pos[None], np.array([yaw + np.pi]), cfg.sampler)[0])
    return candidate_routes(route_table(part.airfield.segments, cfg.routes), cur, pos, yaw, speed,
                            float(cfg.scenes.fut_len), behind)

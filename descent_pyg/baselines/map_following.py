"""Map-following kinematic baseline: keeps the focal agent's current speed along the directed segment
graph from its current segment, one mode per branch (up to ``k``), straightest branches first.

Agents far from the graph (airborne, off-map) fall back to constant velocity.
"""

from __future__ import annotations

from typing import Dict, List, Mapping

import numpy as np
import torch
from torch_geometric.data import HeteroData

from descent_pyg.baselines.constant_velocity import ConstantVelocity, focal_velocity
from descent_pyg.core import keys as K
from descent_pyg.core.config import SamplerConfig
from descent_pyg.core.geometry import to_local, wrap_angle
from descent_pyg.maps.airfield import Airfield
from descent_pyg.sampling.association import current_segments

MAX_GRAPH_DISTANCE_M = 50.0  # farther than this from the current segment -> constant velocity
MIN_SPEED_MPS = 0.5          # slower than this -> stays put
MAX_EXPANSIONS = 2000        # bound on the branch search per agent


def _successors(af: Airfield) -> List[np.ndarray]:
    succ = af.segments.succ
    order = np.argsort(succ[0], kind="stable")
    counts = np.bincount(succ[0], minlength=len(af.segments.length))
    return np.split(succ[1][order], np.cumsum(counts)[:-1])


def branch_paths(af: Airfield, succ: List[np.ndarray], start: int, need_m: float, k: int) -> List[List[int]]:
    """Up to ``k`` segment paths from ``start`` covering ``need_m`` metres (dead ends end early).

    Depth-first, successors ordered by heading change, so the first path is the straightest.
    """
    seg = af.segments
    paths: List[List[int]] = []
    stack = [([start], float(seg.length[start]))]
    expansions = 0
    while stack and len(paths) < k and expansions < MAX_EXPANSIONS:
        path, length = stack.pop()
        expansions += 1
        nxt = succ[path[-1]]
        if length >= need_m or len(nxt) == 0:
            paths.append(path)
            continue
        turn = np.abs(wrap_angle(seg.heading[nxt] - seg.heading[path[-1]]))
        for s in nxt[np.argsort(-turn, kind="stable")]:  # pushed last = popped first = straightest
            if s not in path:
                stack.append((path + [int(s)], length + float(seg.length[s])))
    return paths or [[start]]


def path_positions(af: Airfield, path: List[int], pos: np.ndarray, dists: np.ndarray) -> np.ndarray:
    """World positions ``[F, 2]`` at arc lengths ``dists`` past the projection of ``pos`` on the path."""
    pts = np.concatenate([af.segments.points[s] for s in path])  # [M, 2]
    seglen = np.linalg.norm(np.diff(pts, axis=0), axis=-1)
    cum = np.concatenate([[0.0], np.cumsum(seglen)])
    first = af.segments.points[path[0]]
    s0 = float(np.argmin(np.linalg.norm(first - pos, axis=-1)))
    start = cum[int(s0)]
    target = np.clip(start + dists, 0.0, cum[-1])
    return np.stack([np.interp(target, cum, pts[:, 0]), np.interp(target, cum, pts[:, 1])], -1)


class MapFollowing:
    """Predictor over the airfields of the scored airports.

    Args:
        airfields: airfield per ICAO (e.g. ``dataset.airfields()``).
        num_modes: maximum number of branches ``k``.
        sampler_cfg: association parameters (heading check) for the current segment.
        fut_len: future steps ``F``.
    """

    def __init__(self, airfields: Mapping[str, Airfield], num_modes: int = 4, sampler_cfg: SamplerConfig = SamplerConfig(),
                 fut_len: int = K.FUT_LEN) -> None:
        self.airfields, self.k, self.cfg, self.fut_len = dict(airfields), num_modes, sampler_cfg, fut_len
        self._succ = {icao: _successors(af) for icao, af in self.airfields.items()}
        self._cv = ConstantVelocity(fut_len)

    def __call__(self, batch: HeteroData) -> Dict[str, torch.Tensor]:
        cv = self._cv(batch)
        agent = batch[K.AGENT]
        pos = agent.pos[agent.focal].double().numpy()
        yaw = agent.yaw[agent.focal].double().numpy()
        speed = torch.linalg.norm(focal_velocity(batch)[:, :2], dim=-1).double().numpy()
        airports = batch.airport if isinstance(batch.airport, (list, tuple)) else [batch.airport]
        b = len(pos)
        loc = cv["loc"].repeat(1, self.k, 1, 1).clone()  # [B, k, F, 3]
        dists = np.arange(1, self.fut_len + 1, dtype=np.float64)
        for i in range(b):
            af = self.airfields[airports[i]]
            if speed[i] < MIN_SPEED_MPS:
                loc[i, :, :, :2] = 0.0
                continue
            cur = int(current_segments(af.segments, pos[i:i + 1], yaw[i:i + 1], self.cfg)[0])
            if np.min(np.linalg.norm(af.segments.points[cur] - pos[i], axis=-1)) > MAX_GRAPH_DISTANCE_M:
                continue
            paths = branch_paths(af, self._succ[airports[i]], cur, speed[i] * self.fut_len + 2 * af.segments.length[cur], self.k)
            for m in range(self.k):
                world = path_positions(af, paths[min(m, len(paths) - 1)], pos[i], speed[i] * dists)
                loc[i, m, :, :2] = torch.from_numpy(to_local(world[None], pos[i][None], yaw[i:i + 1])[0]).to(loc)
        return {"loc": loc, "logits": torch.zeros(b, self.k), "focal_pos": cv["focal_pos"], "focal_yaw": cv["focal_yaw"]}

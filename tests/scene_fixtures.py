"""Synthetic scene heterographs that fill every key of the ``core.keys`` schema with plausible values.

Used by the model and loss tests; real scenes come from
``descent_pyg.data``. Positions are metres in the internal frame (x north, y east).
"""

from __future__ import annotations

import math
from typing import Optional

import numpy as np
import torch
from torch_geometric.data import HeteroData

from descent_pyg.core.geometry_t import relative_pose_t
from descent_pyg.core.keys import (
    AGENT,
    AGENT_CLASSES,
    AGENT_TO_AGENT,
    FUT_LEN,
    HIST_LEN,
    SEG_TO_AGENT,
    SEGMENT,
    SEGMENT_TYPES,
    SUCC,
)

SEGMENT_NEIGHBORS = 16
AGENT_RADIUS_M = 1000.0


def _track(rng: np.random.Generator, steps: int, speed: float, sign: int) -> np.ndarray:
    """Smooth constant-turn track in an agent's own frame, ``[steps, 3]`` (x, y m; z normalised)."""
    t = np.arange(1, steps + 1, dtype=np.float64) * sign
    turn = rng.normal(0.0, 0.02)
    heading = turn * t
    x = np.cumsum(np.cos(heading)) * speed * sign
    y = np.cumsum(np.sin(heading)) * speed * sign
    z = np.zeros_like(t) + rng.normal(0, 1e-3)
    return np.stack([x, y, z], -1)


def set_edge_attr(data: HeteroData) -> HeteroData:
    """(Re)compute every ``edge_attr`` from node ``pos``/``yaw`` with ``relative_pose_t`` (src seen from dst)."""
    for et in (SUCC, SEG_TO_AGENT, AGENT_TO_AGENT):
        src, dst = data[et].edge_index
        s, d = data[et[0]], data[et[2]]
        data[et].edge_attr = relative_pose_t(s.pos[src], s.yaw[src], d.pos[dst], d.yaw[dst])
    return data


def random_scene(
    num_agents: int,
    num_segments: int,
    seed: int,
    hist_dim: int = 6,
    hist_len: int = HIST_LEN,
    fut_len: int = FUT_LEN,
    num_points: int = 20,
    isolate_focal: bool = False,
    fut_valid: Optional[int] = None,
) -> HeteroData:
    """One scene with agent 0 as focal.

    Args:
        num_agents: ``A >= 1``.
        num_segments: ``S >= 1``.
        seed: RNG seed.
        hist_dim: 6, or 7 with an interp flag column.
        isolate_focal: drop every agent-agent edge touching the focal agent.
        fut_valid: number of valid future steps of every agent (default: all).
    """
    rng = np.random.default_rng(seed)
    centre = rng.uniform(-3000, 3000, size=2)
    pos = centre + rng.uniform(-600, 600, size=(num_agents, 2))
    yaw = rng.uniform(-math.pi, math.pi, size=num_agents)
    speed = rng.uniform(2.0, 15.0, size=num_agents)
    hist = np.zeros((num_agents, hist_len, hist_dim))
    fut = np.zeros((num_agents, fut_len, 3))
    for a in range(num_agents):
        past = _track(rng, hist_len - 1, speed[a], -1)[::-1]  # steps t-H+1 .. t-1
        hist[a, :-1, :3] = past
        hist[a, :, 3] = speed[a]
        dyaw = rng.normal(0, 0.05, size=hist_len)
        hist[a, :, 4], hist[a, :, 5] = np.cos(dyaw), np.sin(dyaw)
        fut[a] = _track(rng, fut_len, speed[a], 1)
    hist_mask = np.ones((num_agents, hist_len), dtype=bool)
    start = rng.integers(0, hist_len, size=num_agents)
    hist_mask &= np.arange(hist_len)[None] >= start[:, None]
    hist_mask[:, -1] = True
    if hist_dim > 6:
        hist[..., 6] = rng.random((num_agents, hist_len)) < 0.1
    hist[~hist_mask] = 0.0
    fut_mask = np.ones((num_agents, fut_len), dtype=bool)
    if fut_valid is not None:
        fut_mask[:, fut_valid:] = False

    data = HeteroData()
    ag = data[AGENT]
    ag.hist = torch.tensor(hist, dtype=torch.float32)
    ag.hist_mask = torch.tensor(hist_mask)
    ag.pos = torch.tensor(pos, dtype=torch.float32)
    ag.yaw = torch.tensor(yaw, dtype=torch.float32)
    ag.z = torch.tensor(rng.uniform(0, 0.01, size=num_agents), dtype=torch.float32)
    ag.cls = torch.tensor(rng.integers(0, len(AGENT_CLASSES), size=num_agents))
    ag.focal = torch.zeros(num_agents, dtype=torch.bool)
    ag.focal[0] = True
    ag.cur_seg = torch.tensor(rng.integers(-1, num_segments, size=num_agents))
    ag.fut = torch.tensor(fut, dtype=torch.float32)
    ag.fut_mask = torch.tensor(fut_mask)

    sg = data[SEGMENT]
    seg_pos = centre + rng.uniform(-900, 900, size=(num_segments, 2))
    length = rng.uniform(5.0, 30.0, size=num_segments)
    along = np.linspace(-0.5, 0.5, num_points)[None] * length[:, None]
    bend = rng.normal(0, 0.3, size=(num_segments, 1)) * along**2 / np.maximum(length[:, None], 1.0)
    sg.points = torch.tensor(np.stack([along, bend], -1), dtype=torch.float32)
    sg.pos = torch.tensor(seg_pos, dtype=torch.float32)
    sg.yaw = torch.tensor(rng.uniform(-math.pi, math.pi, size=num_segments), dtype=torch.float32)
    sg.seg_type = torch.tensor(rng.integers(0, len(SEGMENT_TYPES), size=num_segments))
    sg.length = torch.tensor(length, dtype=torch.float32)
    sg.global_id = torch.tensor(rng.permutation(10 * num_segments)[:num_segments])

    succ = [(i, i + 1) for i in range(num_segments - 1) if rng.random() < 0.8]
    data[SUCC].edge_index = torch.tensor(succ, dtype=torch.long).view(-1, 2).t().contiguous()
    s2a = [(s, 0) for s in range(num_segments)]
    dist = np.linalg.norm(seg_pos[None] - pos[:, None], axis=-1)  # [A, S]
    for a in range(1, num_agents):
        s2a += [(int(s), a) for s in np.argsort(dist[a])[:SEGMENT_NEIGHBORS]]
    data[SEG_TO_AGENT].edge_index = torch.tensor(s2a, dtype=torch.long).t().contiguous()
    a2a = [
        (i, j)
        for i in range(num_agents)
        for j in range(num_agents)
        if i != j and np.linalg.norm(pos[i] - pos[j]) < AGENT_RADIUS_M and not (isolate_focal and 0 in (i, j))
    ]
    data[AGENT_TO_AGENT].edge_index = torch.tensor(a2a, dtype=torch.long).view(-1, 2).t().contiguous()
    data.airport, data.file, data.frame, data.agent_id = "KBOS", f"synthetic_{seed}.csv", 0, 0
    return set_edge_attr(data)


def move_scene(data: HeteroData, angle: float, shift: tuple) -> HeteroData:
    """Rigidly rotate (by ``angle`` rad about the origin) and translate a scene; edge features recomputed."""
    out = data.clone()
    c, s = math.cos(angle), math.sin(angle)
    rot = torch.tensor([[c, -s], [s, c]], dtype=torch.float32)
    for nt in (AGENT, SEGMENT):
        out[nt].pos = out[nt].pos @ rot.T + torch.tensor(shift, dtype=torch.float32)
        out[nt].yaw = out[nt].yaw + angle
    return set_edge_attr(out)


def permute_scene(data: HeteroData, seed: int) -> HeteroData:
    """Randomly re-order the agents and segments of a scene (and the edges), remapping every index."""
    g = torch.Generator().manual_seed(seed)
    out = data.clone()
    perms = {nt: torch.randperm(data[nt].num_nodes, generator=g) for nt in (AGENT, SEGMENT)}
    inv = {nt: torch.argsort(p) for nt, p in perms.items()}
    for nt, p in perms.items():
        for key, value in data[nt].items():
            out[nt][key] = value[p]
    cur = out[AGENT].cur_seg
    out[AGENT].cur_seg = torch.where(cur >= 0, inv[SEGMENT][cur.clamp_min(0)], cur)
    for et in (SUCC, SEG_TO_AGENT, AGENT_TO_AGENT):
        ei = data[et].edge_index
        order = torch.randperm(ei.shape[1], generator=g)
        out[et].edge_index = torch.stack([inv[et[0]][ei[0]], inv[et[2]][ei[1]]])[:, order]
        out[et].edge_attr = data[et].edge_attr[order]
    return out

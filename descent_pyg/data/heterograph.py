"""One scene window + one focal agent -> one PyG ``HeteroData`` (schema in :mod:`descent_pyg.core.keys`).

Agent features are expressed in each agent's own last-pose frame (t = H-1); segment points in each
segment's own frame; the relations carry relative poses (distance, bearing, heading difference), so the
encoder is invariant to where the scene is (QCNet's design). Targets are the agents' futures in their own
frames; only the focal agent's are scored.
"""

from __future__ import annotations

from typing import Optional, Tuple

import numpy as np
import torch
from torch_geometric.data import HeteroData

from descent_pyg.core import keys as K
from descent_pyg.core.config import SceneConfig
from descent_pyg.core.geometry import relative_pose, to_local, wrap_angle
from descent_pyg.sampling.segment_arrays import segment_arrays


def agent_classes(types: np.ndarray) -> np.ndarray:
    """``[N]`` int64 agent class of Amelia Type codes (codes outside the table: ground vehicle)."""
    types = np.asarray(types)
    cls = np.full(types.shape, K.GROUND_VEHICLE, dtype=np.int64)
    for code, value in K.AMELIA_TYPE_TO_CLASS.items():
        cls[types == code] = value
    return cls


def agent_tensors(seq: np.ndarray, mask: np.ndarray, types: np.ndarray, cfg: SceneConfig) -> dict:
    """Agent node attributes and targets from a scene's sequences.

    Args:
        seq: ``[N, T, 9]`` Amelia SEQ-order features (x/y km, z normalised, Speed kt, Heading deg).
        mask: ``[N, T]`` True at ``[ORG]`` steps.
        types: ``[N]`` Amelia Type codes.
        cfg: scene parameters (``hist_len``, ``encode_interp``).

    Returns:
        dict of numpy arrays keyed like the ``agent`` store (hist, hist_mask, pos, yaw, z, cls, fut, fut_mask).
    """
    h = cfg.hist_len
    xy = seq[:, :, [K.SEQ_X, K.SEQ_Y]] * 1000.0  # [N, T, 2] m
    z = seq[:, :, K.SEQ_Z]
    yaw_all = np.radians(seq[:, :, K.SEQ_HEADING])
    exists = np.isfinite(xy[..., 0]) & np.isfinite(xy[..., 1]) & np.isfinite(z) & np.isfinite(yaw_all)  # [N, T]
    pos, yaw, z_now = xy[:, h - 1], yaw_all[:, h - 1], z[:, h - 1]
    xy_local = to_local(xy, pos, yaw)  # [N, T, 2] in each agent's last-history frame
    dz = z - z_now[:, None]  # [N, T]
    dyaw = wrap_angle(yaw_all[:, :h] - yaw[:, None])
    feats = [xy_local[:, :h, 0], xy_local[:, :h, 1], dz[:, :h], seq[:, :h, K.SEQ_SPEED] * K.KNOTS_TO_MPS,
             np.cos(dyaw), np.sin(dyaw)]
    if cfg.encode_interp:
        feats.append((~mask[:, :h]).astype(np.float64))
    hist = np.stack(feats, -1)  # [N, H, D]
    hist_mask = exists[:, :h]
    hist[~(np.isfinite(hist) & hist_mask[..., None])] = 0.0  # non-finite values and absent steps
    fut = np.concatenate([xy_local[:, h:], dz[:, h:, None]], -1)  # [N, F, 3]
    fut_mask = mask[:, h:] & exists[:, h:]
    # NaN -> 0; an infinite value would stay infinite in float32 (as np.nan_to_num's float64 max does).
    fut[np.isnan(fut)] = 0.0
    z_now = np.where(np.isnan(z_now), 0.0, z_now)
    return {"hist": hist.astype(np.float32), "hist_mask": hist_mask, "pos": pos.astype(np.float32),
            "yaw": yaw.astype(np.float32), "z": z_now.astype(np.float32), "cls": agent_classes(types),
            "fut": fut.astype(np.float32), "fut_mask": fut_mask}


def segment_agent_edges(seg_pos: np.ndarray, agent_pos: np.ndarray, focal: int, k: int) -> np.ndarray:
    """Segment -> agent edges: all segments to the focal agent, the k nearest to every other agent.

    Shapes:
        seg_pos ``[S, 2]``, agent_pos ``[A, 2]`` -> ``[2, E]``.
    """
    s, a = len(seg_pos), len(agent_pos)
    if s == 0:
        return np.zeros((2, 0), dtype=np.int64)
    kk = min(k, s)
    others = np.flatnonzero(np.arange(a) != focal)
    if kk < s and len(others):
        dx = agent_pos[others, None, 0] - seg_pos[None, :, 0]  # [A-1, S]
        dy = agent_pos[others, None, 1] - seg_pos[None, :, 1]
        nearest = np.argpartition(np.sqrt(dx * dx + dy * dy), kk - 1, axis=1)[:, :kk]  # [A-1, kk]
    else:
        nearest = np.tile(np.arange(s), (len(others), 1))
    src = np.concatenate([nearest.reshape(-1), np.arange(s)])
    dst = np.concatenate([np.repeat(others, kk), np.full(s, focal)])
    return np.stack([src, dst]).astype(np.int64, copy=False)


def agent_agent_edges(agent_pos: np.ndarray, radius: float) -> np.ndarray:
    """All ordered agent pairs closer than ``radius`` (no self loops), ``[2, E]``."""
    dx = agent_pos[:, None, 0] - agent_pos[None, :, 0]  # [A, A]
    dy = agent_pos[:, None, 1] - agent_pos[None, :, 1]
    src, dst = np.nonzero((np.sqrt(dx * dx + dy * dy) < radius) & ~np.eye(len(agent_pos), dtype=bool))
    return np.stack([src, dst]).astype(np.int64, copy=False)


def build_scene_graph(
    agents: dict,
    focal: int,
    seg_ids: np.ndarray,
    cur_seg_global: np.ndarray,
    segments,
    cfg: SceneConfig,
    meta: Optional[dict] = None,
    routes: Optional[Tuple[np.ndarray, np.ndarray]] = None,
) -> HeteroData:
    """Assemble the heterograph of one scene.

    Args:
        agents: output of :func:`agent_tensors` (``A`` agents).
        focal: index of the focal agent.
        seg_ids: ``[S]`` sorted unique indices into the airfield's segment table (the sampled context).
        cur_seg_global: ``[A]`` current segment of each agent (global index).
        segments: the airfield's ``SegmentTable`` (sliced through its cached :func:`segment_arrays`).
        cfg: scene parameters (``segment_neighbors``, ``agent_radius_m``).
        meta: graph-level metadata (airport, file, frame, agent_id).
        routes: the focal agent's candidate routes ``(points [C, M, 2], kinds [C, M])`` in its frame
            (:func:`~descent_pyg.sampling.routes.candidate_routes`), stored as ``route`` nodes.

    Returns:
        ``HeteroData`` following :mod:`descent_pyg.core.keys`.
    """
    arrays = segment_arrays(segments)
    data = HeteroData()
    num_agents = len(agents["pos"])
    focal_mask = np.zeros(num_agents, dtype=bool)
    focal_mask[focal] = True
    local = arrays.local_ids(seg_ids)
    store = data[K.AGENT]
    for name, arr in agents.items():
        store[name] = torch.from_numpy(np.ascontiguousarray(arr))
    store.focal = torch.from_numpy(focal_mask)
    store.cur_seg = torch.from_numpy(local[cur_seg_global])
    store.num_nodes = num_agents

    store = data[K.SEGMENT]
    store.points = torch.from_numpy(arrays.points[seg_ids])
    store.pos = torch.from_numpy(arrays.pos[seg_ids])
    store.yaw = torch.from_numpy(arrays.yaw[seg_ids])
    store.seg_type = torch.from_numpy(arrays.seg_type[seg_ids])
    store.length = torch.from_numpy(arrays.length[seg_ids])
    store.global_id = torch.from_numpy(seg_ids.astype(np.int64))
    store.num_nodes = len(seg_ids)

    seg_pos, seg_yaw = arrays.center[seg_ids], arrays.heading[seg_ids]
    a_pos, a_yaw = agents["pos"].astype(np.float64), agents["yaw"].astype(np.float64)
    s2a = segment_agent_edges(seg_pos, a_pos, focal, cfg.segment_neighbors)
    a2a = agent_agent_edges(a_pos, cfg.agent_radius_m)
    # One relative-pose pass over both relations into agents: [E_s2a + E_a2a, 4].
    dst = np.concatenate([s2a[1], a2a[1]])
    attr = relative_pose(np.concatenate([seg_pos[s2a[0]], a_pos[a2a[0]]]),
                         np.concatenate([seg_yaw[s2a[0]], a_yaw[a2a[0]]]), a_pos[dst], a_yaw[dst])
    edges = {K.SUCC: arrays.induced_succ(local), K.SEG_TO_AGENT: (s2a, attr[: s2a.shape[1]]),
             K.AGENT_TO_AGENT: (a2a, attr[s2a.shape[1]:])}
    for etype, (ei, ea) in edges.items():
        store = data[etype]
        store.edge_index = torch.from_numpy(ei)
        store.edge_attr = torch.from_numpy(np.ascontiguousarray(ea))
    if routes is not None:
        store = data[K.ROUTE]
        store.pts = torch.from_numpy(np.ascontiguousarray(routes[0], dtype=np.float32))
        store.kind = torch.from_numpy(np.ascontiguousarray(routes[1], dtype=np.int64))
        store.num_nodes = len(routes[0])
    for key, value in (meta or {}).items():
        data[key] = value
    return data

"""One scene window + one focal agent -> one PyG ``HeteroData`` (schema in :mod:`descent_pyg.core.keys`).

Agent features are expressed in each agent's own last-pose frame (t = H-1); segment points in each
segment's own frame; the relations carry relative poses (distance, bearing, heading difference), so the
encoder is invariant to where the scene is (QCNet's design). Targets are the agents' futures in their own
frames; only the focal agent's are scored.
"""

from __future__ import annotations

from typing import Optional

import numpy as np
import torch
from torch_geometric.data import HeteroData

from descent_pyg.core import keys as K
from descent_pyg.core.config import SceneConfig
from descent_pyg.core.geometry import relative_pose, to_local, wrap_angle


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
    exists = np.isfinite(xy).all(-1) & np.isfinite(z) & np.isfinite(yaw_all)  # [N, T]
    pos, yaw, z_now = xy[:, h - 1], yaw_all[:, h - 1], z[:, h - 1]
    hist_xy = to_local(xy[:, :h], pos, yaw)  # [N, H, 2]
    dyaw = wrap_angle(yaw_all[:, :h] - yaw[:, None])
    feats = [hist_xy[..., 0], hist_xy[..., 1], z[:, :h] - z_now[:, None],
             seq[:, :h, K.SEQ_SPEED] * K.KNOTS_TO_MPS, np.cos(dyaw), np.sin(dyaw)]
    if cfg.encode_interp:
        feats.append((~mask[:, :h]).astype(np.float64))
    hist = np.nan_to_num(np.stack(feats, -1), nan=0.0, posinf=0.0, neginf=0.0)
    hist_mask = exists[:, :h]
    hist[~hist_mask] = 0.0
    fut_xy = to_local(xy[:, h:], pos, yaw)
    fut = np.concatenate([fut_xy, (z[:, h:] - z_now[:, None])[..., None]], -1)  # [N, F, 3]
    fut_mask = mask[:, h:] & exists[:, h:]
    fut = np.nan_to_num(fut, nan=0.0)
    cls = np.array([K.AMELIA_TYPE_TO_CLASS.get(int(t), K.GROUND_VEHICLE) for t in types], dtype=np.int64)
    return {"hist": hist.astype(np.float32), "hist_mask": hist_mask, "pos": pos.astype(np.float32),
            "yaw": yaw.astype(np.float32), "z": np.nan_to_num(z_now).astype(np.float32), "cls": cls,
            "fut": fut.astype(np.float32), "fut_mask": fut_mask}


def induced_edges(edge_index: np.ndarray, node_ids: np.ndarray, num_nodes: int,
                  local: Optional[np.ndarray] = None) -> np.ndarray:
    """Edges of ``edge_index`` with both ends in ``node_ids``, relabelled to positions in ``node_ids``.

    ``local`` (optional) is the precomputed ``[num_nodes]`` map global id -> position (-1 outside).

    Shapes:
        edge_index ``[2, E]``, node_ids ``[S]`` (unique) -> ``[2, E']``.
    """
    if local is None:
        local = np.full(num_nodes, -1, dtype=np.int64)
        local[node_ids] = np.arange(len(node_ids))
    src, dst = local[edge_index[0]], local[edge_index[1]]
    keep = (src >= 0) & (dst >= 0)
    return np.stack([src[keep], dst[keep]])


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
        d = np.linalg.norm(seg_pos[:, None, :] - agent_pos[None, others, :], axis=-1)  # [S, A-1]
        nearest = np.argpartition(d, kk - 1, axis=0)[:kk]  # [kk, A-1]
    else:
        nearest = np.tile(np.arange(s)[:, None], (1, len(others)))
    src = np.concatenate([nearest.T.reshape(-1), np.arange(s)])
    dst = np.concatenate([np.repeat(others, kk), np.full(s, focal)])
    return np.stack([src, dst]).astype(np.int64)


def agent_agent_edges(agent_pos: np.ndarray, radius: float) -> np.ndarray:
    """All ordered agent pairs closer than ``radius`` (no self loops), ``[2, E]``."""
    d = np.linalg.norm(agent_pos[:, None] - agent_pos[None, :], axis=-1)
    src, dst = np.nonzero((d < radius) & ~np.eye(len(agent_pos), dtype=bool))
    return np.stack([src, dst]).astype(np.int64)


def build_scene_graph(
    agents: dict,
    focal: int,
    seg_ids: np.ndarray,
    cur_seg_global: np.ndarray,
    segments,
    cfg: SceneConfig,
    meta: Optional[dict] = None,
) -> HeteroData:
    """Assemble the heterograph of one scene.

    Args:
        agents: output of :func:`agent_tensors` (``A`` agents).
        focal: index of the focal agent.
        seg_ids: ``[S]`` sorted unique indices into the airfield's segment table (the sampled context).
        cur_seg_global: ``[A]`` current segment of each agent (global index).
        segments: the airfield's ``SegmentTable``.
        cfg: scene parameters (``segment_neighbors``, ``agent_radius_m``).
        meta: graph-level metadata (airport, file, frame, agent_id).

    Returns:
        ``HeteroData`` following :mod:`descent_pyg.core.keys`.
    """
    data = HeteroData()
    num_agents = len(agents["pos"])
    focal_mask = np.zeros(num_agents, dtype=bool)
    focal_mask[focal] = True
    local = np.full(len(segments.length), -1, dtype=np.int64)
    local[seg_ids] = np.arange(len(seg_ids))
    for name, arr in agents.items():
        data[K.AGENT][name] = torch.from_numpy(np.ascontiguousarray(arr))
    data[K.AGENT].focal = torch.from_numpy(focal_mask)
    data[K.AGENT].cur_seg = torch.from_numpy(local[cur_seg_global])
    data[K.AGENT].num_nodes = num_agents

    seg_pos = segments.center[seg_ids]
    seg_yaw = segments.heading[seg_ids]
    store = data[K.SEGMENT]
    store.points = torch.from_numpy(np.ascontiguousarray(segments.local_points[seg_ids], dtype=np.float32))
    store.pos = torch.from_numpy(seg_pos.astype(np.float32))
    store.yaw = torch.from_numpy(seg_yaw.astype(np.float32))
    store.seg_type = torch.from_numpy(segments.seg_type[seg_ids].astype(np.int64))
    store.length = torch.from_numpy(segments.length[seg_ids].astype(np.float32))
    store.global_id = torch.from_numpy(seg_ids.astype(np.int64))
    store.num_nodes = len(seg_ids)

    a_pos, a_yaw = agents["pos"].astype(np.float64), agents["yaw"].astype(np.float64)
    node_pose = {K.AGENT: (a_pos, a_yaw), K.SEGMENT: (seg_pos, seg_yaw)}
    edges = {
        K.SUCC: induced_edges(segments.succ, seg_ids, len(segments.length), local),
        K.SEG_TO_AGENT: segment_agent_edges(seg_pos, a_pos, focal, cfg.segment_neighbors),
        K.AGENT_TO_AGENT: agent_agent_edges(a_pos, cfg.agent_radius_m),
    }
    for etype, ei in edges.items():
        (sp, sy), (dp, dy) = node_pose[etype[0]], node_pose[etype[2]]
        data[etype].edge_index = torch.from_numpy(ei)
        data[etype].edge_attr = torch.from_numpy(relative_pose(sp[ei[0]], sy[ei[0]], dp[ei[1]], dy[ei[1]]))
    for key, value in (meta or {}).items():
        data[key] = value
    return data

"""One scene window + one focal agent -> the arrays of one scene heterograph (schema in :mod:`descent_pyg.core.keys`).

Agent features are expressed in each agent's own last-pose frame (t = H-1); segment points in each
segment's own frame; the relations carry relative poses (distance, bearing, heading difference), so the
encoder is invariant to where the scene is (QCNet's design). Targets are the agents' futures in their own
frames; only the focal agent's are scored. Everything here is numpy: :class:`SceneArrays` holds the stores
of a ``HeteroData`` (:func:`descent_pyg.data.heterograph.to_heterodata` converts it without copying), so the
data-only commands (``descent inspect``) build scenes without importing torch.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any, Dict, Optional, Tuple, Union

import numpy as np

from descent_pyg.core import keys as K
from descent_pyg.core.config import SceneConfig
from descent_pyg.core.geometry import relative_pose, to_local, wrap_angle
from descent_pyg.sampling.segment_arrays import segment_arrays

StoreKey = Union[str, Tuple[str, str, str]]  # a node type or an edge type of core.keys


@dataclass
class SceneArrays:
    """The node and edge stores of one scene heterograph as numpy arrays, plus graph-level metadata.

    ``scene[K.AGENT].pos`` / ``scene[K.SUCC].edge_index`` and ``scene.agent_id`` read like the ``HeteroData``.

    Attributes:
        stores: store key -> attribute name -> array (``num_nodes`` an int), in ``HeteroData`` insertion order.
        meta: graph attributes (``airport``, ``file``, ``frame``, ``agent_id``).
    """

    stores: Dict[StoreKey, Dict[str, Any]]
    meta: Dict[str, Any]

    def __getitem__(self, key: StoreKey) -> SimpleNamespace:
        return SimpleNamespace(**self.stores[key])

    def __getattr__(self, name: str) -> Any:
        meta = self.__dict__.get("meta")
        if meta is None or name not in meta:
            raise AttributeError(name)
        return meta[name]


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


def build_scene_arrays(
    agents: dict,
    focal: int,
    seg_ids: np.ndarray,
    cur_seg_global: np.ndarray,
    segments,
    cfg: SceneConfig,
    meta: Optional[dict] = None,
    routes: Optional[Tuple[np.ndarray, np.ndarray]] = None,
) -> SceneArrays:
    """Assemble the arrays of one scene heterograph (the numpy form; :func:`~descent_pyg.data.heterograph.to_heterodata`
    makes the ``HeteroData``).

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
        :class:`SceneArrays` with the stores and keys of :mod:`descent_pyg.core.keys`.
    """
    arrays = segment_arrays(segments)
    num_agents = len(agents["pos"])
    focal_mask = np.zeros(num_agents, dtype=bool)
    focal_mask[focal] = True
    local = arrays.local_ids(seg_ids)
    stores: Dict[StoreKey, Dict[str, Any]] = {}
    stores[K.AGENT] = {**agents, "focal": focal_mask, "cur_seg": local[cur_seg_global], "num_nodes": num_agents}
    stores[K.SEGMENT] = {"points": arrays.points[seg_ids], "pos": arrays.pos[seg_ids], "yaw": arrays.yaw[seg_ids],
                         "seg_type": arrays.seg_type[seg_ids], "length": arrays.length[seg_ids],
                         "global_id": seg_ids.astype(np.int64), "num_nodes": len(seg_ids)}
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
        stores[etype] = {"edge_index": ei, "edge_attr": ea}
    if routes is not None:
        stores[K.ROUTE] = {"pts": np.asarray(routes[0], dtype=np.float32), "kind": np.asarray(routes[1], dtype=np.int64),
                           "num_nodes": len(routes[0])}
    return SceneArrays(stores, dict(meta or {}))

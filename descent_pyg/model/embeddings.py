"""Positional (focal-relative pose) and type embeddings added to the agent and segment tokens."""

from __future__ import annotations

from typing import Dict

import torch
from torch import nn
from torch_geometric.data import HeteroData

from descent_pyg.core.geometry_t import to_local_t, wrap_angle_t
from descent_pyg.core.keys import AGENT, AGENT_CLASSES, SEGMENT, SEGMENT_TYPES
from descent_pyg.model.layers import POS_SCALE_M, mlp, reset_module
from descent_pyg.model.tokens import batch_vector

POSE_FEATURES = 5  # x, y, cos yaw, sin yaw, z


def focal_relative_pose(
    pos: torch.Tensor, yaw: torch.Tensor, z: torch.Tensor, batch: torch.Tensor, focal_idx: torch.Tensor, data: HeteroData
) -> torch.Tensor:
    """Pose of each token in the frame of its scene's focal agent.

    Args:
        pos, yaw, z: token poses (internal metric frame; z normalised, zeros for segments).
        batch: scene index of each token.
        focal_idx: index into ``data['agent']`` of each scene's focal agent.
        data: the batched scene graph.

    Shapes:
        pos ``[N, 2]``, yaw/z/batch ``[N]``, focal_idx ``[B]`` -> ``[N, 5]`` = (x/s, y/s, cos, sin, z),
        ``s = POS_SCALE_M``.
    """
    f_pos = data[AGENT].pos[focal_idx][batch]  # [N, 2]
    f_yaw = data[AGENT].yaw[focal_idx][batch]  # [N]
    xy = to_local_t(pos.unsqueeze(-2), f_pos, f_yaw).squeeze(-2) / POS_SCALE_M
    dyaw = wrap_angle_t(yaw - f_yaw)
    return torch.cat([xy, torch.cos(dyaw)[:, None], torch.sin(dyaw)[:, None], z[:, None]], dim=-1)


class TokenEmbedding(nn.Module):
    """Adds a positional embedding (two-layer MLP on the focal-relative pose) and a type embedding.

    One pose MLP per node type (agents and segments live on different manifolds); agent classes and
    segment types have their own embedding tables sized from ``core.keys``.

    Args:
        dim: Token width ``D``.

    Shapes:
        x_dict ``{agent: [A, D], segment: [S, D]}`` -> same shapes.
    """

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.pose = nn.ModuleDict({AGENT: mlp(POSE_FEATURES, [dim], dim), SEGMENT: mlp(POSE_FEATURES, [dim], dim)})
        self.agent_cls = nn.Embedding(len(AGENT_CLASSES), dim)
        self.seg_type = nn.Embedding(len(SEGMENT_TYPES), dim)
        self.reset_parameters()

    def reset_parameters(self) -> None:
        reset_module(self)

    def forward(self, x_dict: Dict[str, torch.Tensor], data: HeteroData, focal_idx: torch.Tensor) -> Dict[str, torch.Tensor]:
        agent, seg = data[AGENT], data[SEGMENT]
        pose_a = focal_relative_pose(agent.pos, agent.yaw, agent.z, batch_vector(data, AGENT), focal_idx, data)
        seg_z = torch.zeros_like(seg.yaw)
        pose_s = focal_relative_pose(seg.pos, seg.yaw, seg_z, batch_vector(data, SEGMENT), focal_idx, data)
        return {
            AGENT: x_dict[AGENT] + self.pose[AGENT](pose_a) + self.agent_cls(agent.cls),
            SEGMENT: x_dict[SEGMENT] + self.pose[SEGMENT](pose_s) + self.seg_type(seg.seg_type),
        }

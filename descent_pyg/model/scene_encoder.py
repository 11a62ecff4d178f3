"""Sparse scene encoder: relation-specific ``TransformerConv`` layers over the scene heterograph."""

from __future__ import annotations

from typing import Dict, Sequence, Tuple

import torch
from torch import nn
from torch_geometric.data import HeteroData
from torch_geometric.nn import HeteroConv, TransformerConv

from descent_pyg.core.geometry_t import relative_pose_t, wrap_angle_t
from descent_pyg.core.keys import AGENT, AGENT_TO_SEG, EDGE_TYPES, SEG_TO_AGENT, SEGMENT
from descent_pyg.model.layers import POS_SCALE_M, FeedForward, mlp, reset_module

EdgeType = Tuple[str, str, str]
EDGE_FEATURES = 5  # distance / POS_SCALE_M, cos bearing, sin bearing, cos dyaw, sin dyaw


def edge_features(edge_attr: torch.Tensor) -> torch.Tensor:
    """``edge_attr [E, 4]`` (distance m, cos, sin bearing, heading difference rad) -> ``[E, 5]``."""
    dyaw = wrap_angle_t(edge_attr[:, 3])
    return torch.stack(
        [edge_attr[:, 0] / POS_SCALE_M, edge_attr[:, 1], edge_attr[:, 2], torch.cos(dyaw), torch.sin(dyaw)], dim=-1
    )


def _key(edge_type: EdgeType) -> str:
    return "__".join(edge_type)


def agent_to_segment_edges(data: HeteroData) -> Tuple[torch.Tensor, torch.Tensor]:
    """The ``(segment, to, agent)`` edges reversed, with the relative pose of each agent seen from its segment
    (distance, bearing in the segment's frame, the agent's heading against the segment's direction).

    Shapes:
        -> ``(edge_index [2, E], edge_attr [E, 4])``.
    """
    index = data[SEG_TO_AGENT].edge_index.flip(0)  # [2, E]: agent -> segment
    agent, seg = data[AGENT], data[SEGMENT]
    attr = relative_pose_t(agent.pos[index[0]], agent.yaw[index[0]], seg.pos[index[1]], seg.yaw[index[1]])
    return index, attr


class SceneEncoder(nn.Module):
    """Pre-LN ``HeteroConv`` blocks with one ``TransformerConv`` per relation, summed per node type.

    Each layer: ``x = x + Dropout(HeteroConv(LN(x)))`` for node types that receive messages, then a
    per-node-type :class:`FeedForward`. ``TransformerConv`` keeps PyG's default root weight (with it
    the paper settings give 3.2M parameters). Edge features are an MLP embedding (one per relation,
    shared by all layers) of the relative pose in ``edge_attr``. In the last layer only relations (and
    feed-forward blocks) whose destination type is in ``output_types`` are built, so every parameter
    reaches the output that the caller reads (required by DDP).

    Args:
        dim: Token width ``D`` (divisible by ``heads``).
        heads: Attention heads.
        layers: Number of layers.
        dropout: Dropout probability.
        output_types: Node types whose final tokens are consumed downstream.
        agent_to_segment: Add the relation agent -> segment (:func:`agent_to_segment_edges`), so segment tokens
            carry the traffic on them; without it segments hear only their successors.
        map_context: Keep the relation segment -> agent. ``False`` leaves it out: agent tokens then hear no
            segment (the map-context control; :mod:`descent_pyg.experiments.grid`).

    Shapes:
        x_dict ``{agent: [A, D], segment: [S, D]}`` -> ``{agent: [A, D], segment: [S, D]}`` (node types
        not in ``output_types`` are returned as they were before the last layer).
    """

    def __init__(
        self, dim: int, heads: int, layers: int, dropout: float, output_types: Sequence[str] = (AGENT, SEGMENT),
        agent_to_segment: bool = False, map_context: bool = True,
    ) -> None:
        super().__init__()
        self.output_types = tuple(output_types)
        kept = tuple(et for et in EDGE_TYPES if map_context or et != SEG_TO_AGENT)
        self.edge_types = kept + ((AGENT_TO_SEG,) if agent_to_segment else ())
        self.edge_emb = nn.ModuleDict({_key(et): mlp(EDGE_FEATURES, [dim], dim) for et in self.edge_types})
        self.convs = nn.ModuleList()
        self.norms = nn.ModuleList()
        self.ffns = nn.ModuleList()
        self.relations = []
        for layer in range(layers):
            last = layer == layers - 1
            relations = [et for et in self.edge_types if not last or et[2] in self.output_types]
            node_types = sorted({et[2] for et in relations})
            self.relations.append(tuple(relations))
            self.convs.append(
                HeteroConv(
                    {et: TransformerConv(dim, dim // heads, heads=heads, edge_dim=dim, dropout=dropout) for et in relations},
                    aggr="sum",
                )
            )
            self.norms.append(nn.ModuleDict({nt: nn.LayerNorm(dim) for nt in (AGENT, SEGMENT)}))
            self.ffns.append(nn.ModuleDict({nt: FeedForward(dim, dropout) for nt in node_types}))
        self.drop = nn.Dropout(dropout)
        self.reset_parameters()

    def reset_parameters(self) -> None:
        reset_module(self)

    def forward(self, x_dict: Dict[str, torch.Tensor], data: HeteroData) -> Dict[str, torch.Tensor]:
        edge_index, raw = {}, {}
        for et in self.edge_types:
            if et in data.edge_types:
                edge_index[et], raw[et] = data[et].edge_index, data[et].edge_attr
        if AGENT_TO_SEG in self.edge_types and SEG_TO_AGENT in data.edge_types:
            edge_index[AGENT_TO_SEG], raw[AGENT_TO_SEG] = agent_to_segment_edges(data)
        edge_attr = {et: self.edge_emb[_key(et)](edge_features(attr)) for et, attr in raw.items()}
        x = dict(x_dict)
        for conv, norms, ffns, relations in zip(self.convs, self.norms, self.ffns, self.relations):
            present = {et: edge_index[et] for et in relations if et in edge_index}
            normed = {nt: norms[nt](v) for nt, v in x.items()}
            out = conv(normed, present, edge_attr_dict={et: edge_attr[et] for et in present})
            for nt, ffn in ffns.items():
                h = x[nt] + self.drop(out[nt]) if nt in out else x[nt]
                x[nt] = ffn(h)
        return x

"""Index helpers over a (batched) scene heterograph: batch vectors, focal agents, dense scene tokens."""

from __future__ import annotations

from typing import Tuple

import torch
from torch_geometric.data import HeteroData
from torch_geometric.utils import to_dense_batch

from descent_pyg.core.errors import DescentInputError
from descent_pyg.core.keys import AGENT, SEGMENT


def batch_vector(data: HeteroData, node_type: str) -> torch.Tensor:
    """Graph index of every node of ``node_type`` (zeros for an un-batched scene).

    Shapes:
        -> ``[N]`` long.
    """
    store = data[node_type]
    if "batch" in store:
        return store.batch
    return torch.zeros(store.num_nodes, dtype=torch.long, device=store.pos.device)


def num_graphs(data: HeteroData) -> int:
    """Number of scenes in ``data`` (1 for an un-batched scene)."""
    return int(getattr(data, "num_graphs", 1) or 1)


def focal_index(data: HeteroData) -> torch.Tensor:
    """Index (into ``data['agent']``) of each scene's focal agent, in graph order.

    Raises:
        DescentInputError: if a scene does not have exactly one focal agent.

    Shapes:
        -> ``[B]`` long.
    """
    focal = data[AGENT].focal
    batch = batch_vector(data, AGENT)
    idx = torch.nonzero(focal, as_tuple=False).view(-1)
    counts = torch.bincount(batch[idx], minlength=num_graphs(data))
    if idx.numel() != counts.numel() or bool((counts != 1).any()):
        bad = int(torch.nonzero(counts != 1)[0]) if bool((counts != 1).any()) else 0
        raise DescentInputError(f"scene {bad} has {int(counts[bad])} focal agents, expected exactly 1", field="agent.focal")
    return idx[torch.argsort(batch[idx])]


def scene_tokens(
    x_agent: torch.Tensor, x_segment: torch.Tensor, data: HeteroData
) -> Tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Pad the agent and segment tokens of each scene into one dense sequence per scene.

    Within a scene, agents come first (node order), then segments (node order).

    Returns:
        ``(dense, valid, order)``: ``dense [B, N, D]`` tokens, ``valid [B, N]`` bool, and ``order [A + S]``
        such that ``dense[valid]`` equals ``cat([x_agent, x_segment])[order]``.
    """
    b_agent, b_seg = batch_vector(data, AGENT), batch_vector(data, SEGMENT)
    batch = torch.cat([b_agent, b_seg])
    # Stable sort by scene keeps agents before segments and node order inside each scene.
    order = torch.sort(batch, stable=True).indices
    dense, valid = to_dense_batch(torch.cat([x_agent, x_segment])[order], batch[order], batch_size=num_graphs(data))
    return dense, valid, order


def current_segment_index(data: HeteroData) -> torch.Tensor:
    """Index into ``data['segment']`` of every agent's current segment, valid in batches too (-1: none).

    ``agent.cur_seg`` is stored per scene, and PyG's batching does not offset node-level attributes of one store
    by the size of another, so in a batch of several scenes it points into the first scene's segments. This adds
    each scene's segment offset.

    Shapes:
        -> ``[A]`` long.
    """
    cur = data[AGENT].cur_seg
    seg = data[SEGMENT]
    if "ptr" not in seg:
        return cur
    offset = seg.ptr[:-1][batch_vector(data, AGENT)]  # [A]
    return torch.where(cur >= 0, cur + offset, cur)

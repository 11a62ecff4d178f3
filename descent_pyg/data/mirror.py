"""Mirror augmentation: chosen scenes of a batch reflected east-west, as if on a mirror-image airfield.

A left turn becomes a right turn, a branch to the left of the aircraft one to its right, and the scene stays
consistent: the reflection ``(x north, y east) -> (x, -y)`` is applied to every position, heading, local point
set and relative pose of a scene, so its directed graph, candidate routes and ground truth are those of the
reflected airfield. It doubles the turning examples of each side (issue 13: the turning take-offs, 46 of 3384
random training agents, are the scenes the model misses most).

Two consumers read positions in the airport's own frame and must see the real airfield, not its mirror image:
the route-flow embedding (where traffic goes from here, ``model/route_flow.py``) and the map-compliance loss's
distance raster (``training/step.py``). They undo the reflection with
:func:`~descent_pyg.core.geometry.real_frame`, using the batch's graph-level ``mirrored [B]`` flag
(``core.keys.MIRRORED``).

Everything else the network reads is relative (each agent's own frame, segment frames, relative poses), so a
mirrored scene's predictions are the mirror image of the original's: ``tests/test_mirror.py`` checks that, and
that the loss is unchanged. The reflection only changes signs, so applying it twice gives back the batch exactly.
"""

from __future__ import annotations

import torch
from torch_geometric.data import HeteroData

from descent_pyg.core import keys as K
from descent_pyg.core.geometry import mirrored_flags, negate_columns

HIST_Y, HIST_SIN_DYAW = 1, 5  # agent.hist columns that change sign (x, y, z, speed, cos dyaw, sin dyaw[, interp])
POSE_SIGNED = (2, 3)  # edge_attr columns that change sign (distance, cos bearing, sin bearing, heading difference)


def node_scenes(store, device: torch.device) -> torch.Tensor:
    """``[N]`` scene index of each node of a (batched) node store; zeros for a single scene."""
    batch = getattr(store, "batch", None)
    return batch if batch is not None else torch.zeros(store.num_nodes, dtype=torch.long, device=device)


def mirror_scenes(data: HeteroData, which: torch.Tensor) -> HeteroData:
    """Reflect the scenes ``which`` of a (batched) scene heterograph east-west and set ``data.mirrored``
    (xor with an earlier flag, so mirroring twice restores it). The stores get new tensors: the old ones may be
    shared with a scene cache.

    Shapes:
        which ``[B]`` bool (one per scene of ``data``) -> ``data`` (the same object).
    """
    agent, seg = data[K.AGENT], data[K.SEGMENT]
    device = agent.pos.device
    which = which.to(device=device, dtype=torch.bool)
    a_rows = which[node_scenes(agent, device)]
    agent.hist = negate_columns(agent.hist, a_rows, (HIST_Y, HIST_SIN_DYAW))
    agent.fut = negate_columns(agent.fut, a_rows, (1,))
    agent.pos = negate_columns(agent.pos, a_rows, (1,))
    agent.yaw = torch.where(a_rows, -agent.yaw, agent.yaw)
    s_rows = which[node_scenes(seg, device)]
    seg.points = negate_columns(seg.points, s_rows, (1,))
    seg.pos = negate_columns(seg.pos, s_rows, (1,))
    seg.yaw = torch.where(s_rows, -seg.yaw, seg.yaw)
    if K.ROUTE in data.node_types:
        route = data[K.ROUTE]
        route.pts = negate_columns(route.pts, which[node_scenes(route, device)], (1,))
    for etype in (K.SEG_TO_AGENT, K.AGENT_TO_AGENT):  # relative poses seen from the agent (dst)
        if etype in data.edge_types and "edge_attr" in data[etype]:
            store = data[etype]
            store.edge_attr = negate_columns(store.edge_attr, a_rows[store.edge_index[1]], POSE_SIGNED)
    data[K.MIRRORED] = mirrored_flags(data, int(which.numel())).to(device) ^ which
    return data

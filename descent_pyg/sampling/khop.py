"""PRS as PyG k-hop subgraph extraction, and the induced ``succ`` edges of a segment set.

:func:`prs_khop` computes the same sets as :func:`~descent_pyg.sampling.prs.compute_prs` with
``torch_geometric.utils.k_hop_subgraph`` on the segment graph's ``succ`` ``edge_index``
(``flow='target_to_source'`` walks successors, ``flow='source_to_target'`` predecessors), plus the
runway-line completion. Many seeds are processed in one call by replicating the graph once per seed
(block-diagonal, node ids offset by ``copy * N``), so every copy holds exactly one seed's set. It is the
reference the precomputed CSR is tested against; scenes use the CSR (identical, and ~1 µs per lookup).

:func:`induced_succ_edges` keeps the ``succ`` edges inside a segment set, relabelled to the set's local
order (``torch_geometric.utils.subgraph``), i.e. the ``('segment','succ','segment')`` edges of a scene.
"""

from __future__ import annotations

from typing import Any, List, Sequence, Tuple, Union

import numpy as np
import torch
from torch_geometric.utils import k_hop_subgraph, subgraph

from descent_pyg.core.config import SamplerConfig
from descent_pyg.sampling.prs import forward_depths

_MAX_EDGES = 8_000_000  # edges of one replicated graph (bounds memory: ~16 bytes per edge)
_MAX_SEEDS = 1024  # seeds (graph copies) per k_hop_subgraph call


def _replicated_khop(edge_index: torch.Tensor, num_nodes: int, seeds: np.ndarray, hops: int, flow: str) -> List[np.ndarray]:
    """One k_hop_subgraph call over ``len(seeds)`` disjoint copies of the graph; a set per seed."""
    copies = len(seeds)
    offset = (torch.arange(copies, dtype=torch.long) * num_nodes).repeat_interleave(edge_index.shape[1])
    big = edge_index.repeat(1, copies) + offset
    start = torch.as_tensor(seeds, dtype=torch.long) + torch.arange(copies, dtype=torch.long) * num_nodes
    subset, _, _, _ = k_hop_subgraph(start, hops, big, num_nodes=copies * num_nodes, flow=flow)
    copy = (subset // num_nodes).numpy()
    local = (subset % num_nodes).numpy()
    bounds = np.searchsorted(copy, np.arange(copies + 1))  # subset is sorted, so copies are contiguous
    return [local[bounds[i] : bounds[i + 1]] for i in range(copies)]


def _khop_sets(edge_index: torch.Tensor, num_nodes: int, seeds: np.ndarray, hops: int, flow: str) -> List[np.ndarray]:
    if hops == 0:
        return [np.array([s], dtype=np.int64) for s in seeds]
    chunk = max(1, min(_MAX_SEEDS, _MAX_EDGES // max(1, edge_index.shape[1])))
    out: List[np.ndarray] = []
    for lo in range(0, len(seeds), chunk):
        out.extend(_replicated_khop(edge_index, num_nodes, seeds[lo : lo + chunk], hops, flow))
    return out


def prs_khop(
    edge_index: Union[torch.Tensor, np.ndarray],
    seg_type: np.ndarray,
    runway_id: np.ndarray,
    seeds: Sequence[int],
    cfg: SamplerConfig,
) -> List[np.ndarray]:
    """PRS of each seed via ``k_hop_subgraph`` (the reference for the CSR precompute).

    Args:
        edge_index: ``succ`` edges a -> b of the whole airfield (``airfield_to_pyg(af)`` or ``segments.succ``).
        seg_type: Segment types (depth limit by the seed's type).
        runway_id: Runway index per segment, -1 if none.
        seeds: Start segments.
        cfg: Sampler configuration.

    Returns:
        One sorted unique int64 array per seed.

    Shapes:
        edge_index ``[2, E]``, seg_type / runway_id ``[N]``.
    """
    ei = torch.as_tensor(np.asarray(edge_index), dtype=torch.long)
    n = len(seg_type)
    seeds = np.asarray(seeds, dtype=np.int64)
    depth = forward_depths(seg_type, cfg)[seeds]
    rid = np.asarray(runway_id, dtype=np.int64)
    members = [np.flatnonzero(rid == r) for r in range(int(rid.max(initial=-1)) + 1)]
    sets: List[np.ndarray] = [np.empty(0, np.int64)] * len(seeds)
    for d in np.unique(depth):
        pick = np.flatnonzero(depth == d)
        for i, fwd in zip(pick, _khop_sets(ei, n, seeds[pick], int(d), "target_to_source")):
            sets[i] = fwd
    back = _khop_sets(ei, n, seeds, int(cfg.backward_depth), "source_to_target")
    out = []
    for fwd, bwd in zip(sets, back):
        parts = [fwd, bwd]
        if cfg.whole_runway:
            parts += [members[r] for r in np.unique(rid[fwd]) if r >= 0]
        out.append(np.unique(np.concatenate(parts)).astype(np.int64))
    return out


def induced_succ_edges(af_or_edge_index: Any, seg_ids: np.ndarray) -> Tuple[torch.Tensor, torch.Tensor]:
    """``succ`` edges among a segment set, relabelled to positions in ``seg_ids``.

    Args:
        af_or_edge_index: An airfield (its ``segments.succ`` is used) or a ``[2, E]`` edge index.
        seg_ids: The set, sorted unique (as the samplers return it).

    Returns:
        ``(local_edge_index [2, E'], edge_id [E'])``: local indices into ``seg_ids`` and the position of
        each kept edge in the full edge index.
    """
    if hasattr(af_or_edge_index, "segments"):
        edge_index = af_or_edge_index.segments.succ
        num_nodes = len(af_or_edge_index.segments.seg_type)
    else:
        edge_index = af_or_edge_index
        num_nodes = None
    ei = torch.as_tensor(np.asarray(edge_index), dtype=torch.long)
    if num_nodes is None:
        num_nodes = int(max(ei.max().item() + 1 if ei.numel() else 0, int(np.max(seg_ids, initial=-1)) + 1))
    subset = torch.as_tensor(np.asarray(seg_ids), dtype=torch.long)
    local, _, mask = subgraph(subset, ei, relabel_nodes=True, num_nodes=num_nodes, return_edge_mask=True)
    return local, mask.nonzero().view(-1)

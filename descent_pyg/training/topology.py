"""Topology measures of predictions over the directed segment graph: branch hit rate and mode diversity.

Every trajectory (the ground truth and each mode, cut at the ground truth's last valid step, with the focal
agent's current position prepended) becomes a sequence of directed segments:

1. It is thinned to points at least ``SPACING_M`` apart (``max(8 m, path length / 48)``); a point's heading
   is the direction of motion from the previous kept point (the current position keeps the focal yaw), so
   standing still or jitter below the spacing never produces a heading.
2. Each point is associated to a directed segment with
   :func:`descent_pyg.sampling.association.current_segments` (nearest, heading-consistent). Points farther
   than ``MAX_OFF_GRAPH_M`` from their segment (off the graph) and points within ``NODE_CLEAR_M`` of their
   segment's ends (ambiguous between the segments meeting at a node) are dropped; repeats collapse.

The **junction event** of a scene is the first consecutive pair ``(a, b)`` of the ground truth's sequence
with ``b`` a successor of ``a`` and ``a`` a junction (at least two successors). Association may skip one
short segment: when ``b`` is reached from ``a`` in two hops via ``c``, the junction is ``a`` (branch ``c``)
if ``a`` has two successors, else ``c`` (branch ``b``). Scenes without an event are not counted (NaN).
The branch a mode takes at junction ``j`` is the first segment of its sequence (after ``j`` if it visits
``j``) that is a successor of ``j``, or the first hop towards one reached in two hops.

- ``branch_hit``: 1.0 where some mode takes the ground truth's branch.
- ``mode_diversity``: 1.0 where the modes take at least two different branches at that junction.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np
import torch

from descent_pyg.core.config import SamplerConfig
from descent_pyg.core.geometry import point_segment_distance, to_world
from descent_pyg.maps.airfield import Airfield
from descent_pyg.metrics import last_valid_step
from descent_pyg.sampling.association import current_segments

SPACING_M = 8.0          # minimum distance between the kept points of a trajectory
MAX_POINTS = 48          # the spacing grows so that no trajectory keeps more points than this
NODE_CLEAR_M = 3.0       # points this close to an end of their segment are ambiguous at the node
MAX_OFF_GRAPH_M = 30.0   # points farther than this from their segment are off the graph
MEASURES = ("branch_hit", "mode_diversity")


@dataclass
class SegmentGraph:
    """Successor sets of an airfield's directed segments.

    Shapes:
        succ: ``N`` frozensets of segment ids; out_degree ``[N]``.
    """

    succ: List[frozenset]
    out_degree: np.ndarray

    @classmethod
    def of(cls, af: Airfield) -> "SegmentGraph":
        n = len(af.segments)
        src, dst = af.segments.succ
        succ: List[set] = [set() for _ in range(n)]
        for a, b in zip(src.tolist(), dst.tolist()):
            succ[a].add(b)
        return cls([frozenset(s) for s in succ], np.bincount(src, minlength=n))

    def via(self, a: int, b: int) -> Optional[int]:
        """The (smallest) successor ``c`` of ``a`` with ``b`` a successor of ``c``, or None."""
        hops = [c for c in self.succ[a] if b in self.succ[c]]
        return min(hops) if hops else None


def junction_event(seq: Sequence[int], g: SegmentGraph) -> Optional[Tuple[int, int]]:
    """``(junction, branch)`` of the first junction passage of a segment sequence, or None."""
    for a, b in zip(seq, seq[1:]):
        if b in g.succ[a]:
            if g.out_degree[a] >= 2:
                return a, b
            continue
        c = g.via(a, b)
        if c is None:
            continue
        if g.out_degree[a] >= 2:
            return a, c
        if g.out_degree[c] >= 2:
            return c, b
    return None


def branch_taken(seq: Sequence[int], junction: int, g: SegmentGraph) -> Optional[int]:
    """The successor of ``junction`` that a segment sequence leaves it by, or None."""
    start = seq.index(junction) + 1 if junction in seq else 0
    for x in seq[start:]:
        if x in g.succ[junction]:
            return x
        c = g.via(junction, x)
        if c is not None:
            return c
    return None


def scene_measures(gt_seq: Sequence[int], mode_seqs: Sequence[Sequence[int]], g: SegmentGraph) -> Tuple[float, float]:
    """``(branch_hit, mode_diversity)`` of one scene; NaN for both without a junction event."""
    event = junction_event(gt_seq, g)
    if event is None:
        return float("nan"), float("nan")
    branches = {branch_taken(s, event[0], g) for s in mode_seqs} - {None}
    return float(event[1] in branches), float(len(branches) >= 2)


def thin_points(traj: np.ndarray, valid: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Keep points at least the trajectory's spacing apart, heading = direction from the previous kept point.

    Shapes:
        traj ``[M, T, 2]`` (step 0 = current position, heading 0 in the frame of ``traj``), valid ``[M, T]``
        -> keep ``[M, T]`` bool, heading ``[M, T]`` (rad, in the frame of ``traj``).
    """
    step = np.linalg.norm(np.diff(traj, axis=1), axis=-1) * (valid[:, 1:] & valid[:, :-1])  # [M, T-1]
    spacing = np.maximum(SPACING_M, step.sum(-1) / MAX_POINTS)  # [M]
    keep = np.zeros(valid.shape, dtype=bool)
    heading = np.zeros(valid.shape)
    keep[:, 0] = True
    last = traj[:, 0].copy()
    for t in range(1, traj.shape[1]):
        d = traj[:, t] - last
        k = valid[:, t] & (np.hypot(d[:, 0], d[:, 1]) >= spacing)
        keep[:, t] = k
        heading[k, t] = np.arctan2(d[k, 1], d[k, 0])
        last[k] = traj[k, t]
    return keep, heading


def segment_sequences(af: Airfield, world: np.ndarray, yaw: np.ndarray, keep: np.ndarray,
                      cfg: SamplerConfig) -> List[List[int]]:
    """Directed-segment sequence of every trajectory (rules in the module docstring).

    Shapes:
        world ``[M, T, 2]`` (m), yaw ``[M, T]`` (rad, world), keep ``[M, T]`` -> ``M`` lists of segment ids.
    """
    rows, cols = np.nonzero(keep)
    pts = world[rows, cols]  # [Q, 2]
    ids = current_segments(af.segments, pts, yaw[rows, cols], cfg)
    poly = af.segments.points[ids]  # [Q, P, 2]
    off = point_segment_distance(pts[:, None], poly[:, :-1], poly[:, 1:]).min(-1)
    ends = np.minimum(np.linalg.norm(pts - poly[:, 0], axis=-1), np.linalg.norm(pts - poly[:, -1], axis=-1))
    ok = (off <= MAX_OFF_GRAPH_M) & (ends >= NODE_CLEAR_M)
    rows, ids = rows[ok], ids[ok]
    seqs: List[List[int]] = []
    for m in range(len(world)):
        s = ids[rows == m]
        seqs.append(s[np.r_[True, s[1:] != s[:-1]]].tolist() if len(s) else [])
    return seqs


class TopologyScorer:
    """Per-sample ``branch_hit`` and ``mode_diversity`` of predictions over the airfields' segment graphs.

    Args:
        airfields: airfield per ICAO (e.g. ``dataset.airfields()``).
        sampler_cfg: association parameters (heading check).
    """

    def __init__(self, airfields: Mapping[str, Airfield], sampler_cfg: SamplerConfig = SamplerConfig()) -> None:
        self.airfields, self.cfg = dict(airfields), sampler_cfg
        self.graphs = {icao: SegmentGraph.of(af) for icao, af in self.airfields.items()}

    def sequences(self, out: Mapping[str, torch.Tensor], gt: torch.Tensor, mask: torch.Tensor,
                  airports: Sequence[str]) -> List[List[List[int]]]:
        """Directed-segment sequences of a batch: per sample ``[ground truth, mode 1, ..., mode K]``.

        Shapes:
            out["loc"] ``[B, K, F, D]`` (focal frame), out["focal_pos"] ``[B, 2]``, out["focal_yaw"] ``[B]``,
            gt ``[B, F, D]``, mask ``[B, F]`` -> ``B`` lists of ``1 + K`` segment-id lists.
        """
        b, k, f = out["loc"].shape[:3]
        trajs = torch.cat([gt[:, None, :, :2], out["loc"][..., :2]], 1).detach().double().cpu().numpy()  # [B, 1+K, F, 2]
        trajs = np.concatenate([np.zeros((b, 1 + k, 1, 2)), trajs], axis=2)  # step 0: the current position
        upto = np.arange(f)[None] <= last_valid_step(mask).cpu().numpy()[:, None]  # [B, F]
        valid = np.ones((b, 1 + k, f + 1), dtype=bool)
        valid[:, 1:, 1:] = upto[:, None]
        valid[:, 0, 1:] = mask.cpu().numpy()
        keep, heading = thin_points(trajs.reshape(b * (1 + k), f + 1, 2), valid.reshape(b * (1 + k), f + 1))
        pos = out["focal_pos"].detach().double().cpu().numpy()
        yaw0 = out["focal_yaw"].detach().double().cpu().numpy()
        world = to_world(trajs.reshape(b, -1, 2), pos, yaw0).reshape(b * (1 + k), f + 1, 2)
        yaw = heading + np.repeat(yaw0, 1 + k)[:, None]
        result: List[List[List[int]]] = [[] for _ in range(b)]
        for icao in set(airports):
            rows = np.array([i for i, a in enumerate(airports) if a == icao])
            sel = (rows[:, None] * (1 + k) + np.arange(1 + k)).reshape(-1)
            seqs = segment_sequences(self.airfields[icao], world[sel], yaw[sel], keep[sel], self.cfg)
            for j, i in enumerate(rows):
                result[i] = seqs[j * (1 + k):(j + 1) * (1 + k)]
        return result

    def __call__(self, out: Mapping[str, torch.Tensor], gt: torch.Tensor, mask: torch.Tensor,
                 airports: Sequence[str]) -> Dict[str, torch.Tensor]:
        """Measures of a batch (shapes as :meth:`sequences`; each measure ``[B]``, NaN without a junction event)."""
        res = {name: torch.full((len(airports),), float("nan")) for name in MEASURES}
        for i, (own, icao) in enumerate(zip(self.sequences(out, gt, mask, airports), airports)):
            res["branch_hit"][i], res["mode_diversity"][i] = scene_measures(own[0], own[1:], self.graphs[icao])
        return res

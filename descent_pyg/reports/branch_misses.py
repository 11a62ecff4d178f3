"""Why a prediction misses the ground truth's branch: the branch-hit misses of an exported prediction file, by kind.

For every scene with a junction event (:mod:`descent_pyg.training.topology`) that no mode takes on the ground truth's
branch, the miss is put in the first kind that fits:

- ``twin``: some mode leaves the junction on another branch whose path meets the ground truth's branch again within
  ``rejoin_m`` of arc (both counted from the junction), e.g. a fillet and the corner it cuts. The mode then runs
  where the ground truth runs, a few metres to the side, and the measure still counts a miss.
- ``elsewhere``: no mode leaves the junction at all (they stop short of it, turn off before it, or go the other way).
- ``other_branch``: the modes leave the junction only on branches that part from the ground truth's.

``backward`` counts the scenes whose ground truth ends behind the agent (more than ``BEHIND_M`` against its heading,
e.g. after a pushback), and how many of them no mode ends behind. The split is by operation
(:mod:`descent_pyg.metrics.operation`), read from the prediction file.
"""

from __future__ import annotations

from pathlib import Path
from typing import Dict, List, Mapping, Set

import numpy as np
import torch

from descent_pyg.core.config import SamplerConfig
from descent_pyg.maps.airfield import Airfield
from descent_pyg.metrics import last_valid_step
from descent_pyg.training.topology import SegmentGraph, TopologyScorer, branch_taken, junction_event

KINDS = ("twin", "elsewhere", "other_branch")
REJOIN_M = 60.0  # arc from the junction within which two branches that meet again count as twins
BEHIND_M = 20.0  # an end point this far behind the agent (against its heading) is "behind"


def ahead_within(g: SegmentGraph, length: np.ndarray, start: int, within_m: float) -> Set[int]:
    """Segments reachable from ``start`` whose start lies less than ``within_m`` of arc past the start of ``start``."""
    seen, stack = {start}, [(start, float(length[start]))]
    while stack:
        seg, reach = stack.pop()
        if reach >= within_m:
            continue
        for nxt in g.succ[seg]:
            if nxt not in seen:
                seen.add(nxt)
                stack.append((nxt, reach + float(length[nxt])))
    return seen


def miss_kind(gt_seq: List[int], mode_seqs: List[List[int]], g: SegmentGraph, length: np.ndarray,
              rejoin_m: float = REJOIN_M) -> str:
    """``"hit"``, ``"none"`` (no junction event) or one of :data:`KINDS` for one scene (rules in the module docstring)."""
    event = junction_event(gt_seq, g)
    if event is None:
        return "none"
    branches = {branch_taken(s, event[0], g) for s in mode_seqs} - {None}
    if event[1] in branches:
        return "hit"
    if not branches:
        return "elsewhere"
    mine = ahead_within(g, length, event[1], rejoin_m)
    if any(ahead_within(g, length, b, rejoin_m) & mine for b in branches):
        return "twin"
    return "other_branch"


def branch_misses(predictions: Mapping[str, np.ndarray], airfields: Mapping[str, Airfield],
                  sampler_cfg: SamplerConfig = SamplerConfig(), rejoin_m: float = REJOIN_M,
                  batch_size: int = 256) -> Dict[str, Dict[str, float]]:
    """Branch-hit misses of a prediction file by operation (and ``"all"``).

    Args:
        predictions: The arrays of ``descent evaluate --export-predictions`` (``loc``, ``gt``, ``mask``,
            ``focal_pos``, ``focal_yaw``, ``airport``, ``operation``).
        airfields: Airfield per ICAO.

    Returns:
        ``{operation: {"junction_scenes", "branch_hit", <kind>: share of the junction scenes, "backward",
        "backward_uncovered"}}``.
    """
    scorer = TopologyScorer(airfields, sampler_cfg)
    loc, gt, mask = predictions["loc"], predictions["gt"], predictions["mask"].astype(bool)
    ops = [str(o) for o in predictions["operation"]]
    airports = [str(a) for a in predictions["airport"]]
    kinds: List[str] = []
    for lo in range(0, len(gt), batch_size):
        sl = slice(lo, lo + batch_size)
        out = {"loc": torch.from_numpy(loc[sl]), "focal_pos": torch.from_numpy(predictions["focal_pos"][sl]),
               "focal_yaw": torch.from_numpy(predictions["focal_yaw"][sl])}
        seqs = scorer.sequences(out, torch.from_numpy(gt[sl]), torch.from_numpy(mask[sl]), airports[sl])
        for own, icao in zip(seqs, airports[sl]):
            kinds.append(miss_kind(own[0], own[1:], scorer.graphs[icao], airfields[icao].segments.length, rejoin_m))
    n = len(gt)
    last = last_valid_step(torch.from_numpy(mask)).numpy()  # [N]
    gt_end_x = gt[np.arange(n), last, 0]
    behind = gt_end_x < -BEHIND_M
    uncovered = behind & ~(loc[:, :, -1, 0] < -BEHIND_M).any(1)
    kind = np.array(kinds)
    op = np.array(ops)
    result: Dict[str, Dict[str, float]] = {}
    for name in sorted(set(ops)) + ["all"]:
        rows = np.ones(n, bool) if name == "all" else op == name
        junction = rows & (kind != "none")
        cell = {"scenes": int(rows.sum()), "junction_scenes": int(junction.sum()),
                "branch_hit": float((kind[junction] == "hit").mean()) if junction.any() else float("nan")}
        for k in KINDS:
            cell[k] = float((kind[junction] == k).mean()) if junction.any() else float("nan")
        cell["backward"] = int(behind[rows].sum())
        cell["backward_uncovered"] = int(uncovered[rows].sum())
        result[name] = cell
    return result


def misses_markdown(result: Mapping[str, Mapping[str, float]]) -> str:
    """:func:`branch_misses` as a markdown table."""
    lines = ["| operation | scenes | junction scenes | branch hit | " + " | ".join(f"miss: {k}" for k in KINDS)
             + " | GT ends behind | ... no mode behind |", "|---" * (6 + len(KINDS)) + "|"]
    for name, c in result.items():
        lines.append(f"| {name} | {c['scenes']} | {c['junction_scenes']} | {c['branch_hit']:.3f} | "
                     + " | ".join(f"{c[k]:.3f}" for k in KINDS) + f" | {c['backward']} | {c['backward_uncovered']} |")
    return "\n".join(lines)


def load_predictions(path: Path) -> Dict[str, np.ndarray]:
    """The arrays of a prediction file written by ``descent evaluate --export-predictions``."""
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}

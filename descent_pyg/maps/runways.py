"""Runway lines: find each physical runway as one straight line and rebuild its node chain.

AmeliaMaps extended every runway *way* by 1609 m at both ends; where OSM split a runway into several
ways (KEWR, KMSY, KDCA) the pieces overlap collinearly and are joined by 180° reversals. Here runway
edges (``keys.RUNWAY``) are clustered into lines (same axis direction within ``ANGLE_TOL_DEG`` and
on the same line within ``LINE_TOL_M``), every runway node of a line is projected onto the fitted axis,
nodes that then coincide are merged, and the line's edges are rebuilt as one chain in axis order
(only across stretches the original edges covered). Nodes on two lines (crossing runways) go to the
intersection point. Runway edges on no line are re-typed as taxiway and counted.

Naming (best effort): the number is the *true* axis heading / 10 (real designators use the magnetic
heading, so they may differ by one or two from the published ones); parallel lines get L/C/R from the
lateral offset seen along the lower-numbered direction.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, List, Tuple

import numpy as np

from descent_pyg.core import keys

ANGLE_TOL_DEG = 2.0
LINE_TOL_M = 10.0
SEED_MIN_LEN_M = 20.0
MIN_RUNWAY_LEN_M = 1000.0
LINK_ANGLE_DEG = 5.0
MAX_GAP_M = 300.0
PARALLEL_TOL_DEG = 5.0
FOLD_COS = -0.9


@dataclass
class RunwayLine:
    """A fitted runway axis: ``point + t * direction``; ``t_min..t_max`` the covered extent (m)."""

    point: np.ndarray
    direction: np.ndarray
    t_min: float
    t_max: float


def _weighted_median(values: np.ndarray, weights: np.ndarray) -> float:
    order = np.argsort(values)
    cum = np.cumsum(weights[order])
    return float(values[order][np.searchsorted(cum, 0.5 * cum[-1])])


def _fit(xy_a: np.ndarray, xy_b: np.ndarray) -> RunwayLine:
    """Robust line through edges ``[K, 2]`` (a) -> (b): length-weighted median axis angle and offset.

    The median ignores the 1-2° bends AmeliaMaps' extensions sometimes have (KSFO), so the axis follows
    the longest straight stretch.
    """
    d = xy_b - xy_a
    w = np.maximum(np.linalg.norm(d, axis=1), 1e-9)
    ang = np.arctan2(d[:, 1], d[:, 0]) % np.pi
    ref = 0.5 * np.arctan2((w * np.sin(2 * ang)).sum(), (w * np.cos(2 * ang)).sum())
    dev = (ang - ref + np.pi / 2) % np.pi - np.pi / 2
    theta = ref + _weighted_median(dev, w)
    direction = np.array([np.cos(theta), np.sin(theta)])
    normal = np.array([-direction[1], direction[0]])
    mid = 0.5 * (xy_a + xy_b)
    rho = _weighted_median(mid @ normal, w)
    t = np.concatenate([xy_a @ direction, xy_b @ direction])
    centre = rho * normal + 0.5 * (t.min() + t.max()) * direction
    half = 0.5 * (t.max() - t.min())
    return RunwayLine(centre, direction, -half, half)


def axis_offsets(line: RunwayLine, xy: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Along-axis coordinate ``t`` and perpendicular distance of points ``[K, 2]``."""
    rel = xy - line.point
    t = rel @ line.direction
    perp = np.abs(rel[:, 0] * line.direction[1] - rel[:, 1] * line.direction[0])
    return t, perp


def _straight_links(xy: np.ndarray, edges: np.ndarray, sel: np.ndarray) -> np.ndarray:
    """Pairs (into ``sel``) of runway edges meeting at a node straight on or folding back 180°."""
    ends = np.concatenate([edges[sel], edges[sel][:, ::-1]])
    which = np.concatenate([np.arange(len(sel))] * 2)
    vec = xy[ends[:, 1]] - xy[ends[:, 0]]
    vec = vec / np.maximum(np.linalg.norm(vec, axis=1, keepdims=True), 1e-9)
    order = np.argsort(ends[:, 0], kind="stable")
    ends, vec, which = ends[order], vec[order], which[order]
    bounds = np.r_[0, np.nonzero(np.diff(ends[:, 0]))[0] + 1, len(ends)]
    cos_tol = np.cos(np.radians(LINK_ANGLE_DEG))
    pairs = []
    for s, e in zip(bounds[:-1], bounds[1:]):
        if e - s >= 2:
            i, j = np.nonzero(np.triu(np.abs(vec[s:e] @ vec[s:e].T) >= cos_tol, 1))
            pairs.extend(zip(which[s + i], which[s + j]))
    return np.asarray(pairs, dtype=np.int64).reshape(-1, 2)


def _ends(line: RunwayLine) -> np.ndarray:
    return line.point + np.outer([line.t_min, line.t_max], line.direction)


def _near_ends(li: RunwayLine, lj: RunwayLine) -> bool:
    """True when an end of ``lj`` lies on ``li``'s axis within ``MAX_GAP_M`` of ``li``'s extent."""
    t, perp = axis_offsets(li, _ends(lj))
    gap = np.maximum(np.maximum(li.t_min - t, t - li.t_max), 0.0)
    return bool(((perp < LINE_TOL_M) & (gap < MAX_GAP_M)).any())


def _merge_collinear(lines: List[RunwayLine], labels: np.ndarray) -> np.ndarray:
    """Relabel groups on one axis (within ``ANGLE_TOL_DEG``) with an end on the other's line near its
    extent: overlapping ghost pieces and extensions cut off by a dog-leg (KSFO)."""
    cos_tol = np.cos(np.radians(ANGLE_TOL_DEG))
    pairs = []
    for i, li in enumerate(lines):
        for j in range(i + 1, len(lines)):
            lj = lines[j]
            if abs(li.direction @ lj.direction) < cos_tol:
                continue
            if _near_ends(li, lj) or _near_ends(lj, li):
                pairs.append((i, j))
    if not pairs:
        return labels
    from descent_pyg.maps.graph_ops import component_labels

    return component_labels(len(lines), np.asarray(pairs))[labels]


def cluster_runway_edges(xy: np.ndarray, edges: np.ndarray, is_runway: np.ndarray) -> Tuple[List[RunwayLine], np.ndarray]:
    """Group runway edges into straight lines (one per physical runway).

    Edges meeting straight on or folding back at a node are chained; chains on the same line whose
    extents overlap are merged; groups shorter than ``MIN_RUNWAY_LEN_M`` are not runways.

    Args:
        xy: ``[V, 2]`` node positions (m).
        edges: ``[E, 2]`` undirected edges.
        is_runway: ``[E]`` bool, edges of runway type.

    Returns:
        ``(lines, edge_line)`` with ``edge_line`` ``[E]`` int64 line index, -1 for non-runway edges and
        runway edges on no line.
    """
    from descent_pyg.maps.graph_ops import component_labels

    sel = np.nonzero(is_runway)[0]
    edge_line = np.full(len(edges), -1, dtype=np.int64)
    if len(sel) == 0:
        return [], edge_line
    labels = component_labels(len(sel), _straight_links(xy, edges, sel))
    for _ in range(2):
        groups = [np.nonzero(labels == k)[0] for k in range(labels.max() + 1)]
        lines = [_fit(xy[edges[sel[g], 0]], xy[edges[sel[g], 1]]) for g in groups]
        labels = np.unique(_merge_collinear(lines, labels), return_inverse=True)[1]
    groups = [np.nonzero(labels == k)[0] for k in range(labels.max() + 1)]
    lines = [_fit(xy[edges[sel[g], 0]], xy[edges[sel[g], 1]]) for g in groups]
    keep = [k for k, line in enumerate(lines) if line.t_max - line.t_min >= MIN_RUNWAY_LEN_M]
    for new, k in enumerate(keep):
        edge_line[sel[groups[k]]] = new
    return [lines[k] for k in keep], edge_line


def count_fold_backs(xy: np.ndarray, edges: np.ndarray, edge_line: np.ndarray) -> int:
    """Number of 180° reversals: pairs of same-line edges leaving one node in the same direction."""
    folds = 0
    for k in range(int(edge_line.max()) + 1 if len(edge_line) else 0):
        sel = edges[edge_line == k]
        ends = np.concatenate([sel, sel[:, ::-1]])
        vec = xy[ends[:, 1]] - xy[ends[:, 0]]
        vec = vec / np.maximum(np.linalg.norm(vec, axis=1, keepdims=True), 1e-9)
        order = np.argsort(ends[:, 0], kind="stable")
        ends, vec = ends[order], vec[order]
        starts = np.r_[0, np.nonzero(np.diff(ends[:, 0]))[0] + 1, len(ends)]
        for s, e in zip(starts[:-1], starts[1:]):
            if e - s >= 2:
                cos = vec[s:e] @ vec[s:e].T
                folds += int((np.triu(cos, 1) > -FOLD_COS).sum())
    return folds


def runway_name(direction: np.ndarray, suffix: str, shift: int = 0) -> Tuple[str, bool]:
    """Name like ``04R/22L`` from an axis direction; returns (name, axis points along the low number)."""
    heading = np.degrees(np.arctan2(direction[1], direction[0])) % 360.0
    low_is_forward = heading < 180.0
    low = heading if low_is_forward else heading - 180.0
    n1 = (int(round(low / 10.0)) + shift - 1) % 36 + 1
    n2 = (n1 + 18 - 1) % 36 + 1
    swap = {"L": "R", "R": "L"}
    first, second = (f"{n1:02d}{suffix}", f"{n2:02d}{swap.get(suffix, suffix)}")
    return (f"{first}/{second}" if n1 < n2 else f"{second}/{first}"), low_is_forward


def low_direction(d: np.ndarray) -> np.ndarray:
    return d if np.degrees(np.arctan2(d[1], d[0])) % 360.0 < 180.0 else -d


def parallel_suffixes(lines: List[RunwayLine]) -> Dict[int, Tuple[str, int]]:
    """(L/C/R suffix, number shift) per line among parallels, seen along the lower-numbered direction.

    More than three parallels are split at the widest lateral gap into complexes numbered n, n+1
    from left to right (as KLAX's 6L/6R and 7L/7R).
    """
    cos_tol = np.cos(np.radians(PARALLEL_TOL_DEG))
    groups: List[List[int]] = []
    for k, line in enumerate(lines):
        for grp in groups:
            if abs(lines[grp[0]].direction @ line.direction) >= cos_tol:
                grp.append(k)
                break
        else:
            groups.append([k])
    out: Dict[int, Tuple[str, int]] = {}
    for grp in groups:
        d = low_direction(lines[grp[0]].direction)
        left = np.array([d[1], -d[0]])
        offs = np.array([float(lines[k].point @ left) for k in grp])
        order = np.argsort(-offs)
        complexes = [list(order)]
        while max(len(c) for c in complexes) > 3:
            big = max(range(len(complexes)), key=lambda i: len(complexes[i]))
            c = complexes[big]
            cut = int(np.argmax(-np.diff(offs[c]))) + 1
            complexes[big:big + 1] = [c[:cut], c[cut:]]
        for shift, comp in enumerate(complexes):
            labels = {1: [""], 2: ["L", "R"], 3: ["L", "C", "R"]}[len(comp)]
            for i, lab in zip(comp, labels):
                out[grp[i]] = (lab, shift)
    return out


def runway_type_mask(edge_type: np.ndarray) -> np.ndarray:
    """Bool ``[E]``: edges of runway type."""
    return edge_type == keys.RUNWAY

"""Statistics, GraphML export and pictures of one scene heterograph (``descent inspect``).

Every function takes the scene as :class:`~descent_pyg.data.scene_arrays.SceneArrays` (numpy) or as the
``HeteroData`` made from it: attributes are read through ``np.asarray``, so torch is not needed.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Dict, Sequence, Tuple

import networkx as nx
import numpy as np

from descent_pyg.core import keys as K
from descent_pyg.core.geometry import to_world
from descent_pyg.viz.figures import save_figure

TYPE_COLORS = {K.TAXIWAY: "tab:blue", K.RUNWAY: "tab:red", K.HOLD_LINE: "tab:orange"}
CURRENT_COLOR = "lime"
Scene = Any  # SceneArrays or the HeteroData made from it


def focal_row(data: Scene) -> int:
    """Row of the (single) focal agent."""
    return int(np.flatnonzero(np.asarray(data[K.AGENT].focal))[0])


def subgraph_stats(data: Scene, segments: Any) -> Dict[str, Any]:
    """JSON-ready statistics of a scene: segments by type, reach, edge counts, focal state.

    Args:
        data: The scene (schema in :mod:`descent_pyg.core.keys`; :class:`SceneArrays` or ``HeteroData``).
        segments: The airfield's ``SegmentTable`` (for the segment polylines).

    Returns:
        ``{num_segments, segments_by_type, reach_m, farthest_segment_m, edges, focal}``; ``reach_m`` is the
        sum of the selected segments' lengths, ``farthest_segment_m`` the largest distance from the focal
        agent to any point of a selected segment.
    """
    seg, ag = data[K.SEGMENT], data[K.AGENT]
    f = focal_row(data)
    gid, types = np.asarray(seg.global_id), np.asarray(seg.seg_type)
    pos = np.asarray(ag.pos[f], dtype=np.float64)
    far = float(np.linalg.norm(segments.points[gid] - pos, axis=-1).max()) if len(gid) else 0.0
    cur = int(ag.cur_seg[f])
    focal = {"row": f, "agent_id": data.agent_id, "pos_m": [round(float(v), 2) for v in pos],
             "yaw_rad": round(float(ag.yaw[f]), 4), "speed_mps": round(float(ag.hist[f, -1, 3]), 3),
             "type": K.AGENT_CLASSES[int(ag.cls[f])],
             "current_segment": {"local": cur, "global": int(gid[cur]) if cur >= 0 else -1,
                                 "type": K.SEGMENT_TYPES[int(types[cur])] if cur >= 0 else None}}
    return {"num_agents": int(ag.num_nodes), "num_segments": int(seg.num_nodes),
            "segments_by_type": {name: int((types == t).sum()) for t, name in enumerate(K.SEGMENT_TYPES)},
            "reach_m": round(float(np.asarray(seg.length, dtype=np.float64).sum()), 1), "farthest_segment_m": round(far, 1),
            "edges": {"__".join(et): int(data[et].edge_index.shape[1]) for et in K.EDGE_TYPES}, "focal": focal}


def to_networkx_segments(data: Scene) -> nx.DiGraph:
    """Segment nodes (``global_id``, ``seg_type`` name, ``length``, ``x``, ``y``, ``yaw``) and ``succ`` edges."""
    seg = data[K.SEGMENT]
    g = nx.DiGraph()
    for i in range(int(seg.num_nodes)):
        g.add_node(i, global_id=int(seg.global_id[i]), seg_type=K.SEGMENT_TYPES[int(seg.seg_type[i])],
                   length=float(seg.length[i]), x=float(seg.pos[i, 0]), y=float(seg.pos[i, 1]), yaw=float(seg.yaw[i]))
    g.add_edges_from(np.asarray(data[K.SUCC].edge_index).T.tolist())
    return g


def write_graphml(data: Scene, path: Path) -> Path:
    """Write :func:`to_networkx_segments` of ``data`` as GraphML."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    nx.write_graphml(to_networkx_segments(data), path)
    return path


def draw_scene(ax: Any, data: Scene, segments: Any, title: str) -> None:
    """One panel: map (grey), selected segments by type, histories, focal future, current segment.

    Plot axes: y = east horizontal, x = north vertical (metres), equal aspect.
    """
    from matplotlib.collections import LineCollection

    pts = segments.points  # [N, P, 2] x north, y east
    ax.add_collection(LineCollection(pts[..., ::-1], colors="0.85", linewidths=0.6))
    seg, ag = data[K.SEGMENT], data[K.AGENT]
    gid, types = np.asarray(seg.global_id), np.asarray(seg.seg_type)
    for t, color in TYPE_COLORS.items():
        sel = gid[types == t]
        if len(sel):
            ax.add_collection(LineCollection(pts[sel][..., ::-1], colors=color, linewidths=1.4,
                                             label=f"{K.SEGMENT_TYPES[t]} ({len(sel)})"))
    f = focal_row(data)
    cur = int(ag.cur_seg[f])
    if cur >= 0:
        c = pts[gid[cur]]
        ax.plot(c[:, 1], c[:, 0], color=CURRENT_COLOR, linewidth=4, zorder=4, label="current segment")
    apos, ayaw = np.asarray(ag.pos, dtype=np.float64), np.asarray(ag.yaw, dtype=np.float64)
    hist, hist_mask = np.asarray(ag.hist, dtype=np.float64), np.asarray(ag.hist_mask)
    for a in range(int(ag.num_nodes)):
        h = hist[a, :, :2][hist_mask[a]]
        w = to_world(h, apos[a], ayaw[a])
        ax.plot(w[:, 1], w[:, 0], color="k" if a == f else "0.4", linewidth=1.5 if a == f else 0.8, zorder=5)
        ax.plot(apos[a, 1], apos[a, 0], "o", color="k" if a == f else "0.4", markersize=4, zorder=6)
    fut = np.asarray(ag.fut, dtype=np.float64)[f, :, :2][np.asarray(ag.fut_mask)[f]]
    if len(fut):
        w = to_world(fut, apos[f], ayaw[f])
        ax.plot(w[:, 1], w[:, 0], color="magenta", linewidth=2, zorder=6, label="focal future")
    span = np.concatenate([pts[gid].reshape(-1, 2), apos]) if len(gid) else apos
    lo, hi = span.min(0) - 50.0, span.max(0) + 50.0
    ax.set_xlim(lo[1], hi[1])
    ax.set_ylim(lo[0], hi[0])
    ax.set_aspect("equal")
    ax.set_xlabel("y east (m)")
    ax.set_ylabel("x north (m)")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=6, loc="best")


def plot_scenes(panels: Sequence[Tuple[str, Scene]], segments: Any, path: Path) -> Path:
    """Side-by-side panels ``(title, scene)`` written as one PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(panels), figsize=(6 * len(panels), 6), squeeze=False)
    for ax, (title, data) in zip(axes[0], panels):
        draw_scene(ax, data, segments, title)
    return save_figure(fig, path, dpi=120)

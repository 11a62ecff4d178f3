"""Summary statistics and a rendering of an airfield (used by ``descent maps``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Dict

import numpy as np

from descent_pyg.core import keys

_LABEL_INSET_M = 1200.0  # label inside the 1609 m approach extension, near the threshold
_COLOURS = {keys.TAXIWAY: "tab:blue", keys.RUNWAY: "tab:red", keys.HOLD_LINE: "tab:orange"}


def airfield_stats(field_: "object") -> Dict[str, Any]:
    """JSON-ready summary: counts by type, runways, longest segment per type, repairs, timing."""
    seg = field_.segments
    out: Dict[str, Any] = {"airport": field_.icao, "source": field_.source, "num_segments": int(len(seg))}
    out["by_type"] = {name: int((seg.seg_type == k).sum()) for k, name in enumerate(keys.SEGMENT_TYPES)}
    out["num_runways"] = len(field_.runways)
    out["runway_names"] = [r.name for r in field_.runways]
    out["max_segment_length_m"] = {name: round(float(seg.length[seg.seg_type == k].max(initial=0.0)), 3)
                                   for k, name in enumerate(keys.SEGMENT_TYPES)}
    out["num_succ_edges"] = int(seg.succ.shape[1])
    out["num_nodes"] = int(len(field_.node_xy))
    out["num_hold_lines"] = int(len(field_.hold_line_xy))
    out["repairs"] = dict(field_.repairs)
    out["sdf_shape"] = list(field_.sdf.grid.shape)
    out["build_seconds"] = round(float(field_.build_seconds), 4)
    out["cached"] = bool(field_.cached)
    return out


def render_airfield(field_: "object", out: Path, dpi: int = 150) -> Path:
    """Draw segments coloured by type (y = east horizontal, x = north vertical) with runway names."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    seg = field_.segments
    fig, ax = plt.subplots(figsize=(10, 10))
    fwd = np.arange(0, len(seg), 2)
    for k, name in enumerate(keys.SEGMENT_TYPES):
        sel = fwd[seg.seg_type[fwd] == k]
        lines = seg.points[sel][:, :, ::-1]  # (east, north) for plotting
        ax.add_collection(LineCollection(lines, colors=_COLOURS[k], linewidths=1.5 if k == keys.RUNWAY else 0.7, label=name))
    for r in field_.runways:
        along = (r.end_b - r.end_a) / max(float(np.linalg.norm(r.end_b - r.end_a)), 1e-9)
        at = r.end_a + along * min(_LABEL_INSET_M, 0.5 * float(np.linalg.norm(r.end_b - r.end_a)))
        ax.text(at[1], at[0], r.name, fontsize=9, ha="center", va="center", bbox={"fc": "white", "alpha": 0.7, "lw": 0})
    ax.autoscale()
    ax.set_aspect("equal")
    ax.set_xlabel("y east (m)")
    ax.set_ylabel("x north (m)")
    ax.set_title(f"{field_.icao}: {len(seg)} directed segments, {len(field_.runways)} runways")
    ax.legend(loc="upper right")
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return out

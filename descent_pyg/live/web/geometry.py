"""The airfield as the page draws it, from the same segment graph the model uses.

Coordinates are Amelia's frame, metres north (``x``) / east (``y``) of the airport reference point,
rounded to :data:`XY_DECIMALS`; the page maps east to the right and north up.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Dict, List

import numpy as np

from descent_pyg.core import keys as K

if TYPE_CHECKING:
    from descent_pyg.maps.airfield import Airfield

XY_DECIMALS = 1
LABEL_OFFSET_M = 90.0  # runway designators sit this far beyond their threshold
SEGMENT_KINDS = {K.TAXIWAY: "taxiway", K.RUNWAY: "runway", K.HOLD_LINE: "hold_line"}


def _xy(points: np.ndarray) -> List[List[float]]:
    """``[P, 2]`` metres -> nested lists rounded to :data:`XY_DECIMALS`."""
    return np.round(np.asarray(points, dtype=np.float64), XY_DECIMALS).tolist()


def runway_labels(name: str, end_a: np.ndarray, end_b: np.ndarray) -> List[Dict[str, object]]:
    """Each end's designator just outside its threshold: ``"04R/22L"`` puts ``04R`` at the end from which
    one flies about 040°. Shapes: ends ``[2]`` (m, north / east)."""
    parts = [p.strip() for p in str(name).split("/")]
    axis = np.asarray(end_b, float) - np.asarray(end_a, float)
    length = float(np.hypot(*axis)) or 1.0
    heading = float(np.degrees(np.arctan2(axis[1], axis[0]))) % 360.0  # from end a to end b
    digits = "".join(ch for ch in parts[0] if ch.isdigit())
    first_at_a = not digits or abs((int(digits) * 10.0 - heading + 180.0) % 360.0 - 180.0) <= 90.0
    names = parts if len(parts) == 2 and first_at_a else (parts[::-1] if len(parts) == 2 else [parts[0], ""])
    out_a = np.asarray(end_a, float) - axis / length * LABEL_OFFSET_M
    out_b = np.asarray(end_b, float) + axis / length * LABEL_OFFSET_M
    return [{"name": n, "xy": _xy(xy)} for n, xy in zip(names, (out_a, out_b)) if n]


def airfield_geometry(af: Airfield, runway_half_width_m: float) -> Dict[str, object]:
    """Drawable JSON of ``af``.

    Each undirected segment appears once (the segment table holds both travel directions as rows
    ``2k`` / ``2k+1``; the even rows are kept).

    Args:
        af: the session's airfield.
        runway_half_width_m: half width of a runway strip as the alerts use it (m).

    Returns:
        ``{"icao", "segments": {"taxiway": [[[x, y], ...], ...], "runway": [...], "hold_line": [...]},
        "runways": [{"name", "ends": [[x, y], [x, y]], "half_width_m"}], "hold_lines": [[x, y], ...],
        "bounds": [[min x, min y], [max x, max y]]}``.
    """
    seg = af.segments
    segments: Dict[str, list] = {name: [] for name in SEGMENT_KINDS.values()}
    for i in range(0, len(seg), 2):
        segments[SEGMENT_KINDS.get(int(seg.seg_type[i]), "taxiway")].append(_xy(seg.points[i]))
    runways = [{"name": r.name, "ends": _xy(np.stack([r.end_a, r.end_b])), "half_width_m": float(runway_half_width_m),
                "labels": runway_labels(r.name, r.end_a, r.end_b)} for r in af.runways]
    pts = seg.points.reshape(-1, 2) if len(seg) else np.zeros((1, 2))
    return {"icao": af.icao, "segments": segments, "runways": runways, "hold_lines": _xy(af.hold_line_xy.reshape(-1, 2)),
            "bounds": _xy(np.stack([pts.min(0), pts.max(0)]))}

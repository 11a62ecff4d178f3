"""Amelia's ``assets/<icao>/limits.json`` (AMELIA_FORMAT.md §2.2) and the plausible range of every CSV value.

:func:`plausible_ranges` gives the inclusive ``[lo, hi]`` that the trajectory reader accepts per numeric
column. Positions are bounded by the airport's geofence (the registry's SWIM fence, which the Amelia
pipeline applies to every row) widened by :data:`POSITION_MARGIN_KM`; the bounds do not depend on a
limits.json, whose statistics come from one file only (AMELIA_FORMAT.md §2.2, quirk).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any, Dict, Mapping, Tuple

import numpy as np

from descent_pyg.core.airports import Airport
from descent_pyg.core.errors import DescentInputError

LIMIT_COLUMNS = ("Altitude", "Speed", "Heading", "Lat", "Lon", "Range", "Bearing", "x", "y")
REQUIRED_KEYS = ("airport_name", "airport_id", "ref_lat", "ref_lon", "range_scale", "ll_offset",
                 "espg_4326", "espg_3857", "limits")
BOX_KEYS = ("north", "east", "south", "west")
STAT_KEYS = ("min", "max", "mean", "std")

# Plausible values (documented in docs/reliability.md). The margin is ~2.5x the 3-degree glide-path distance
# at the highest Amelia-10 ceiling (2620 ft ~ 15 km), so rows from wider fences or one's own processing
# are kept; the check catches corrupt cells and unit mix-ups (metres written as km), not the geofence.
POSITION_MARGIN_KM = 40.0
# Altitude (ft): the registry ceiling (rows are strictly below it in SWIM) plus this margin; floor for
# barometric altitudes of sea-level airports on high-pressure days.
ALTITUDE_MARGIN_FT = 2000.0
ALTITUDE_FLOOR_FT = -2000.0
ALTITUDE_ENVELOPE_FT = (ALTITUDE_FLOOR_FT, 60000.0)  # limits.json Altitude min/max (above any ceiling)
MAX_SPEED_KT = 1000.0
HEADING_RANGE_DEG = (0.0, 360.0)  # [0, 360) wrapped; 360 itself appears after rounding
BEARING_TOL_RAD = 1e-4  # geographiclib azi1 is in (-pi, pi]; CSVs round it to 6 decimals
MAX_FRAME = 86400  # Frame counts seconds from the file's first row; files are 3600 s windows
KM_PER_DEG_LAT_MIN = 110.574  # WGS84, at the equator (the shortest degree of latitude)
KM_PER_DEG_LON_EQUATOR = 111.320


def limits_path(data_root: Path, icao: str) -> Path:
    """``<root>/assets/<icao>/limits.json``."""
    return Path(data_root) / "assets" / icao.lower() / "limits.json"


def read_limits(path: Path) -> Dict[str, Any]:
    """Load and validate a limits.json; raises :class:`DescentInputError` naming the file and key."""
    path = Path(path)
    if not path.is_file():
        raise DescentInputError("limits.json not found", file=path)
    try:
        raw = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DescentInputError(f"not valid JSON ({exc})", file=path) from None
    if not isinstance(raw, dict):
        raise DescentInputError("top level must be an object", file=path)
    for key in ("ref_lat", "ref_lon", "limits"):
        if key not in raw:
            raise DescentInputError("missing key", file=path, field=key)
    for key, lo, hi in (("ref_lat", -90, 90), ("ref_lon", -180, 180)):
        val = raw[key]
        if not isinstance(val, (int, float)) or isinstance(val, bool) or not (lo <= val <= hi):
            raise DescentInputError(f"must be a number in [{lo}, {hi}], got {val!r}", file=path, field=key)
    if "range_scale" in raw and not _finite_positive(raw["range_scale"]):
        raise DescentInputError(f"must be a positive number, got {raw['range_scale']!r}", file=path, field="range_scale")
    lim = raw["limits"]
    if not isinstance(lim, dict) or "Altitude" not in lim:
        raise DescentInputError("missing limits.Altitude", file=path, field="limits.Altitude")
    for col, stats in lim.items():
        if not isinstance(stats, dict):
            raise DescentInputError("must be an object with min/max/mean/std", file=path, field=f"limits.{col}")
        for key in ("min", "max"):
            val = stats.get(key)
            if not isinstance(val, (int, float)) or isinstance(val, bool) or not math.isfinite(val):
                raise DescentInputError(f"must be a finite number, got {val!r}", file=path, field=f"limits.{col}.{key}")
    alt = lim["Altitude"]
    if not alt["max"] > alt["min"]:
        raise DescentInputError("max must exceed min", file=path, field="limits.Altitude")
    lo, hi = ALTITUDE_ENVELOPE_FT
    if not (lo <= alt["min"] and alt["max"] <= hi):
        raise DescentInputError(f"min and max must lie in [{lo:g}, {hi:g}] ft, got [{alt['min']!r}, {alt['max']!r}]",
                                file=path, field="limits.Altitude")
    return raw


def plausible_ranges(airport: Airport) -> Dict[str, Tuple[float, float]]:
    """Inclusive ``(lo, hi)`` of every numeric trajectory-CSV column except Type (a code, checked apart).

    Frame (s) and ID are non-negative integers; Altitude (ft) from :data:`ALTITUDE_FLOOR_FT` to the
    ceiling plus :data:`ALTITUDE_MARGIN_FT`; Speed (kt) up to :data:`MAX_SPEED_KT`; Heading (deg) in
    [0, 360]; x, y (km, x north) within the fence's bounding box widened by :data:`POSITION_MARGIN_KM`,
    Lat/Lon (deg) within the fence's box widened by the same distance, Range (km) up to the farthest
    corner of the x/y box, Bearing (rad) in [-pi, pi] (both as the frame defines them).
    """
    margin = POSITION_MARGIN_KM
    (x_lo, y_lo), (x_hi, y_hi) = airport.fence_bounds_metric() / 1000.0 + np.array([[-margin], [margin]])
    fence = np.concatenate(airport.fences)  # [P, 2] (lat, lon)
    d_lat = margin / KM_PER_DEG_LAT_MIN
    lat_lo, lat_hi = max(float(fence[:, 0].min()) - d_lat, -90.0), min(float(fence[:, 0].max()) + d_lat, 90.0)
    d_lon = margin / (KM_PER_DEG_LON_EQUATOR * math.cos(math.radians(max(abs(lat_lo), abs(lat_hi)))))
    bearing = math.pi + BEARING_TOL_RAD
    return {
        "Frame": (0, MAX_FRAME), "ID": (0, np.iinfo(np.int64).max),
        "Altitude": (ALTITUDE_FLOOR_FT, airport.max_alt_ft + ALTITUDE_MARGIN_FT), "Speed": (0.0, MAX_SPEED_KT),
        "Heading": HEADING_RANGE_DEG, "Lat": (lat_lo, lat_hi),
        "Lon": (max(float(fence[:, 1].min()) - d_lon, -180.0), min(float(fence[:, 1].max()) + d_lon, 180.0)),
        "Range": (0.0, math.hypot(max(-x_lo, x_hi), max(-y_lo, y_hi))), "Bearing": (-bearing, bearing),
        "x": (float(x_lo), float(x_hi)), "y": (float(y_lo), float(y_hi)),
    }


def _finite_positive(val: Any) -> bool:
    return isinstance(val, (int, float)) and not isinstance(val, bool) and math.isfinite(val) and val > 0


def write_limits(path: Path, content: Mapping[str, Any]) -> None:
    """Write limits.json atomically (temporary file + rename)."""
    missing = [k for k in REQUIRED_KEYS if k not in content]
    if missing:
        raise ValueError(f"limits content lacks keys {missing}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(content, indent=2, sort_keys=True))
    os.replace(tmp, path)

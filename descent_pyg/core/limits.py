"""Reading and writing Amelia's ``assets/<icao>/limits.json`` (AMELIA_FORMAT.md §2.2)."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any, Dict, Mapping

from descent_pyg.core.errors import DescentInputError

LIMIT_COLUMNS = ("Altitude", "Speed", "Heading", "Lat", "Lon", "Range", "Bearing", "x", "y")
REQUIRED_KEYS = ("airport_name", "airport_id", "ref_lat", "ref_lon", "range_scale", "ll_offset",
                 "espg_4326", "espg_3857", "limits")
BOX_KEYS = ("north", "east", "south", "west")
STAT_KEYS = ("min", "max", "mean", "std")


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
    return raw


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

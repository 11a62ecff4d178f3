"""Airport registry: the ten Amelia-10 airports shipped with the package.

Each entry comes from ``descent_pyg/assets/airports/<icao>.yaml`` (AmeliaSWIM ``conf/airports``):
reference point (origin of Amelia's x/y), ``max_alt`` (ft) and the geofence polygon (lat, lon pairs).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, Dict, List, Sequence, Union

import numpy as np
import yaml

from descent_pyg.core.errors import DescentInputError
from descent_pyg.core.geodesy import AirportFrame

AIRPORTS: tuple = ("KBOS", "KDCA", "KEWR", "KJFK", "KLAX", "KMDW", "KMSY", "KSEA", "KSFO", "PANC")


def assets_dir() -> Path:
    """Folder of the shipped assets (maps, airports, licences)."""
    return Path(str(resources.files("descent_pyg") / "assets"))


@dataclass(frozen=True)
class Airport:
    """One airport of the registry.

    Attributes:
        icao: upper-case ICAO code.
        ref_lat, ref_lon: reference point (degrees).
        max_alt_ft: altitude ceiling of the data (ft; rows must be strictly below).
        fences: one or more ``[P, 2]`` polygons (lat, lon) degrees; a point is inside the fence when it
            is inside any of them (KSEA's fence has several parts).
    """

    icao: str
    ref_lat: float
    ref_lon: float
    max_alt_ft: float
    fences: tuple

    @property
    def frame(self) -> AirportFrame:
        return AirportFrame(self.ref_lat, self.ref_lon)

    def fence_metric(self) -> List[np.ndarray]:
        """Fence polygons in the internal metric frame, each ``[P, 2]`` metres."""
        return [self.frame.latlon_to_metric(f[:, 0], f[:, 1]) for f in self.fences]

    def fence_bounds_metric(self) -> np.ndarray:
        """``[2, 2]`` = (min corner, max corner) of all fence polygons, metres."""
        pts = np.concatenate(self.fence_metric(), axis=0)
        return np.stack([pts.min(0), pts.max(0)])

    def inside_fence(self, lat: np.ndarray, lon: np.ndarray) -> np.ndarray:
        """Point-in-polygon test of WGS84 points against the fence (inside any part, even-odd rule)."""
        pts = np.stack([np.atleast_1d(np.asarray(lat, dtype=np.float64)), np.atleast_1d(np.asarray(lon, dtype=np.float64))], -1)
        inside = np.zeros(len(pts), dtype=bool)
        for poly in self.fences:
            inside |= points_in_polygon(pts, poly)
        return inside


def points_in_polygon(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Even-odd point-in-polygon, vectorised over points.

    Shapes:
        points ``[N, 2]``, polygon ``[P, 2]`` -> bool ``[N]``.
    """
    pts = np.atleast_2d(points)
    px, py = pts[:, 0:1], pts[:, 1:2]
    ax, ay = polygon[:, 0], polygon[:, 1]
    bx, by = np.roll(ax, -1), np.roll(ay, -1)
    crosses = (ay > py) != (by > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_at = ax + (py - ay) * (bx - ax) / (by - ay)
    return np.logical_and(crosses, px < x_at).sum(axis=1) % 2 == 1


def normalize_icao(icao: str) -> str:
    """Upper-case ICAO, validated against the registry."""
    code = str(icao).strip().upper()
    if code not in AIRPORTS:
        raise DescentInputError(f"unknown airport '{icao}'; known: {', '.join(AIRPORTS)}")
    return code


def parse_airports(values: Union[str, Sequence[str]]) -> List[str]:
    """``'all'``, one code, or a list of codes -> validated list of ICAO codes."""
    items = [values] if isinstance(values, str) else list(values)
    out: List[str] = []
    for item in items:
        for part in str(item).split(","):
            if part.strip().lower() == "all":
                out.extend(AIRPORTS)
            elif part.strip():
                out.append(normalize_icao(part))
    return list(dict.fromkeys(out))


def _read_airport_yaml(path: Path) -> Airport:
    try:
        raw = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise DescentInputError(f"cannot read airport file: {exc}", file=path) from None
    try:
        raw_fence = raw["fence"]
        parts = raw_fence if _is_multi_polygon(raw_fence) else [raw_fence]
        fences = tuple(np.asarray(p, dtype=np.float64) for p in parts)
        airport = Airport(
            icao=str(raw["airport"]).upper(),
            ref_lat=float(raw["ref_lat"]),
            ref_lon=float(raw["ref_lon"]),
            max_alt_ft=float(raw["max_alt"]),
            fences=fences,
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise DescentInputError(f"malformed airport file ({exc})", file=path) from None
    for fence in fences:
        if fence.ndim != 2 or fence.shape[1] != 2 or len(fence) < 3:
            raise DescentInputError("fence must be a list of at least 3 [lat, lon] pairs", file=path, field="fence")
    return airport


def _is_multi_polygon(raw: Any) -> bool:
    return isinstance(raw, list) and len(raw) > 0 and isinstance(raw[0], list) and len(raw[0]) > 0 and isinstance(raw[0][0], list)


@functools.lru_cache(maxsize=None)
def get_airport(icao: str) -> Airport:
    """Registry entry of one airport (cached)."""
    code = normalize_icao(icao)
    return _read_airport_yaml(assets_dir() / "airports" / f"{code.lower()}.yaml")


def all_airports() -> Dict[str, Airport]:
    """Every registry entry, keyed by ICAO."""
    return {code: get_airport(code) for code in AIRPORTS}


def airport_indices(names: Union[str, Sequence[str], None], airports: Sequence[str]) -> List[int]:
    """Index in ``airports`` of each scene's airport (a batch's ``airport`` attribute: one name or a list).

    Raises:
        DescentInputError: for scenes without an airport, or with one outside ``airports``.
    """
    if names is None:
        raise DescentInputError("the scenes carry no airport (data.airport)", field="airport")
    names = list(names) if isinstance(names, (list, tuple)) else [names]
    lookup = {a: i for i, a in enumerate(airports)}
    unknown = sorted({str(n) for n in names if n not in lookup})
    if unknown:
        raise DescentInputError(f"unknown airport(s) {unknown}; known: {', '.join(airports)}", field="airport")
    return [lookup[n] for n in names]

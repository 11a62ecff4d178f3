"""Writers of the Amelia-10 on-disk layout (docs/format.md §1.2, §1.3, §2.1, §2.2).

- ``ROOT/raw_trajectories/<icao>/<ICAO>_<count>_<unix_start>.csv``: header, no index, columns
  :data:`CSV_COLUMNS`, fixed float precision so the same rows give byte-identical files;
- ``ROOT/assets/<icao>/limits.json``: every key of §2.2, statistics over all written rows;
- ``ROOT/graph_data_a10v01os/<icao>/semantic_graph.pkl``: written by :mod:`descent_pyg.maps.amelia_pkl`.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path
from typing import Dict, Mapping

import numpy as np

from descent_pyg.core.airports import Airport
from descent_pyg.core.limits import LIMIT_COLUMNS, limits_path, write_limits
from descent_pyg.maps.amelia_pkl import write_semantic_graph_for_airport

log = logging.getLogger(__name__)

CSV_COLUMNS = ("Frame", "ID", "Altitude", "Speed", "Heading", "Lat", "Lon", "Range", "Bearing", "Type", "Interp", "x", "y")
DECIMALS = {"Altitude": 2, "Speed": 4, "Heading": 4, "Lat": 8, "Lon": 8, "Range": 6, "Bearing": 6, "Type": 1, "x": 6, "y": 6}
ROW_FORMAT = ",".join(["%d", "%d"] + [f"%.{DECIMALS[c]}f" for c in CSV_COLUMNS[2:10]] + ["%s"] + [f"%.{DECIMALS[c]}f" for c in ("x", "y")])
GRAPH_VERSION = "a10v01os"
RANGE_SCALE = 1000.0
LL_OFFSET = 0.002
MERCATOR_R = 6378137.0
AIRPORT_NAMES = {
    "KBOS": "Boston Logan International", "KDCA": "Ronald Reagan Washington National",
    "KEWR": "Newark Liberty International", "KJFK": "John F. Kennedy International",
    "KLAX": "Los Angeles International", "KMDW": "Chicago Midway International",
    "KMSY": "Louis Armstrong New Orleans International", "KSEA": "Seattle-Tacoma International",
    "KSFO": "San Francisco International", "PANC": "Ted Stevens Anchorage International",
}


def csv_path(root: Path, icao: str, count: int, unix_start: int) -> Path:
    """``ROOT/raw_trajectories/<icao>/<ICAO>_<count>_<unix_start>.csv``."""
    return Path(root) / "raw_trajectories" / icao.lower() / f"{icao.upper()}_{count}_{unix_start}.csv"


def graph_path(root: Path, icao: str) -> Path:
    """``ROOT/graph_data_a10v01os/<icao>/semantic_graph.pkl``."""
    return Path(root) / f"graph_data_{GRAPH_VERSION}" / icao.lower() / "semantic_graph.pkl"


def quantise(rows: Mapping[str, np.ndarray]) -> Dict[str, np.ndarray]:
    """Round every float column to its written precision (so limits match the files exactly)."""
    return {k: (np.round(v, DECIMALS[k]) if k in DECIMALS else v) for k, v in rows.items()}


def write_csv(path: Path, rows: Mapping[str, np.ndarray]) -> int:
    """Write one hour of rows (keys of :data:`descent_pyg.sim.sensor.OBS_FIELDS`, ``t`` relative to the window).

    Rows are sorted by (time, ID); ``Frame`` counts seconds from the first row (Amelia re-zeroes it).
    Returns the number of rows written.
    """
    order = np.lexsort((rows["ID"], rows["t"]))
    frame = rows["t"][order] - (rows["t"][order][0] if len(order) else 0)
    interp = np.where(rows["org"][order], "[ORG]", "[INT]")
    cols = [frame, rows["ID"][order]] + [rows[c][order] for c in CSV_COLUMNS[2:10]] + [interp, rows["x"][order], rows["y"][order]]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = [",".join(CSV_COLUMNS)]
    lines.extend(ROW_FORMAT % vals for vals in zip(*(c.tolist() for c in cols)))
    path.write_text("\n".join(lines) + "\n")
    return len(order)


class LimitsAccumulator:
    """Running min/max/mean/std (ddof=1, as pandas) of the limit columns over all written rows."""

    def __init__(self) -> None:
        self.n = 0
        self.stats: Dict[str, np.ndarray] = {c: np.array([math.inf, -math.inf, 0.0, 0.0]) for c in LIMIT_COLUMNS}

    def add(self, rows: Mapping[str, np.ndarray]) -> None:
        """Fold one file's rows in."""
        if len(rows["t"]) == 0:
            return
        self.n += len(rows["t"])
        for c in LIMIT_COLUMNS:
            v = np.asarray(rows[c], dtype=np.float64)
            st = self.stats[c]
            st[0], st[1] = min(st[0], v.min()), max(st[1], v.max())
            st[2] += v.sum()
            st[3] += (v * v).sum()

    def content(self, airport: Airport) -> Dict[str, object]:
        """The limits.json dictionary (§2.2); bounding boxes from the data extent padded by ``ll_offset``."""
        if self.n < 2:
            raise ValueError("limits need at least two written rows")
        lim = {}
        for c, (lo, hi, s1, s2) in self.stats.items():
            mean = s1 / self.n
            var = max(s2 - self.n * mean * mean, 0.0) / (self.n - 1)
            lim[c] = {"min": float(lo), "max": float(hi), "mean": float(mean), "std": float(math.sqrt(var))}
        box = {"north": lim["Lat"]["max"] + LL_OFFSET, "east": lim["Lon"]["max"] + LL_OFFSET,
               "south": lim["Lat"]["min"] - LL_OFFSET, "west": lim["Lon"]["min"] - LL_OFFSET}
        return {
            "airport_name": AIRPORT_NAMES.get(airport.icao, airport.icao), "airport_id": airport.icao.lower(),
            "ref_lat": airport.ref_lat, "ref_lon": airport.ref_lon, "range_scale": RANGE_SCALE,
            "ll_offset": LL_OFFSET, "espg_4326": box, "espg_3857": mercator_box(box), "limits": lim,
        }

    def write(self, root: Path, airport: Airport) -> Path:
        """Write ``ROOT/assets/<icao>/limits.json``."""
        path = limits_path(root, airport.icao)
        write_limits(path, self.content(airport))
        return path


def mercator_box(box: Mapping[str, float]) -> Dict[str, float]:
    """Spherical-mercator (EPSG:3857) metres of a lat/lon box with keys north/east/south/west."""
    def y(lat: float) -> float:
        return MERCATOR_R * math.log(math.tan(math.pi / 4 + math.radians(lat) / 2))

    def x(lon: float) -> float:
        return MERCATOR_R * math.radians(lon)

    return {"north": y(box["north"]), "east": x(box["east"]), "south": y(box["south"]), "west": x(box["west"])}


def write_graph(root: Path, icao: str) -> Path:
    """``semantic_graph.pkl`` of one airport via the maps layer."""
    path = graph_path(root, icao)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_semantic_graph_for_airport(icao, path)
    return path

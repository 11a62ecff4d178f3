"""Where an airport's map comes from: the shipped OSM file or a user's Amelia data root."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import List, Optional, Union

from descent_pyg.core.airports import Airport, get_airport, normalize_icao
from descent_pyg.core.errors import DescentInputError
from descent_pyg.core.limits import limits_path, read_limits
from descent_pyg.maps.raw import RawGraph

DEFAULT_GRAPH_VERSION = "a10v01os"


@dataclass(frozen=True)
class MapSource:
    """One map file: ``kind`` is ``'osm'`` or ``'pkl'``; ``extra`` lists further files that shape the
    result (limits.json for a pkl) and so enter the cache key."""

    icao: str
    airport: Airport
    path: Path
    kind: str
    extra: tuple = ()

    def read(self) -> RawGraph:
        if self.kind == "osm":
            from descent_pyg.maps.osm import read_osm

            return read_osm(self.path)
        from descent_pyg.maps.amelia_pkl import raw_graph_from_pkl

        return raw_graph_from_pkl(self.path)


def find_semantic_graph(data_root: Path, icao: str) -> Path:
    """``<root>/graph_data_<ver>/<icao>/semantic_graph.pkl`` (a10v01os preferred, then sorted order)."""
    root = Path(data_root)
    if not root.is_dir():
        raise DescentInputError("data root not found", file=root)
    dirs: List[Path] = sorted(root.glob("graph_data_*"))
    dirs.sort(key=lambda d: d.name != f"graph_data_{DEFAULT_GRAPH_VERSION}")
    for d in dirs:
        for name in (icao.lower(), icao.upper()):
            cand = d / name / "semantic_graph.pkl"
            if cand.is_file():
                return cand
    raise DescentInputError(f"no graph_data_*/{icao.lower()}/semantic_graph.pkl for {icao}", file=root)


def resolve_source(icao: str, data_root: Optional[Union[str, Path]] = None) -> MapSource:
    """The map source of an airport (see :func:`descent_pyg.maps.airfield.load_airfield`)."""
    code = normalize_icao(icao)
    airport = get_airport(code)
    if data_root is None:
        from descent_pyg.maps.osm import shipped_map_path

        return MapSource(code, airport, shipped_map_path(code), "osm")
    pkl = find_semantic_graph(Path(data_root), code)
    lim_path = limits_path(Path(data_root), code)
    limits = read_limits(lim_path)
    airport = dataclasses.replace(airport, ref_lat=float(limits["ref_lat"]), ref_lon=float(limits["ref_lon"]))
    return MapSource(code, airport, pkl, "pkl", (lim_path,))

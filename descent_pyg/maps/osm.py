"""Reader of the shipped OSMnx XML semantic graphs (``assets/maps/<icao>.osm.gz``, docs/format.md §2.6).

Each ``<node>`` has ``lat``/``lon`` and one tag ``node_type``; each ``<way>`` is one undirected edge
(two ``<nd ref>``; a longer way is read as its chain of consecutive pairs). Plain ``.osm`` files are read
too.
"""

from __future__ import annotations

import gzip
import xml.etree.ElementTree as ET
import zlib
from pathlib import Path
from typing import List, Union

import numpy as np

from descent_pyg.core.airports import assets_dir, normalize_icao
from descent_pyg.core.errors import DescentInputError
from descent_pyg.core.number_text import INTEGER_TEXT, NUMBER_TEXT
from descent_pyg.maps.raw import RawGraph, build_raw_graph


def shipped_map_path(icao: str) -> Path:
    """``descent_pyg/assets/maps/<icao>.osm.gz`` of a registry airport."""
    return assets_dir() / "maps" / f"{normalize_icao(icao).lower()}.osm.gz"


def read_osm_bytes(path: Union[str, Path]) -> bytes:
    """Raw XML bytes of an ``.osm`` or ``.osm.gz`` file (errors name the file)."""
    path = Path(path)
    if not path.is_file():
        raise DescentInputError("map file not found", file=path)
    try:
        data = path.read_bytes()
        if data[:2] == b"\x1f\x8b":
            data = gzip.decompress(data)
    except (OSError, EOFError, zlib.error) as exc:
        raise DescentInputError(f"cannot read map file ({exc})", file=path) from None
    return data


def read_osm(path: Union[str, Path]) -> RawGraph:
    """Parse an OSM XML semantic graph into a :class:`RawGraph`.

    Raises:
        DescentInputError: missing/truncated file, malformed XML, nodes without ``lat``/``lon``/``node_type``,
            NaN or out-of-range coordinates, ways with fewer than two nodes or unknown node refs.
    """
    data = read_osm_bytes(path)
    try:
        root = ET.fromstring(data)
    except ET.ParseError as exc:
        raise DescentInputError(f"malformed XML ({exc})", file=path) from None
    if root.tag != "osm":
        raise DescentInputError(f"root element is <{root.tag}>, expected <osm>", file=path)
    ids: List[int] = []
    lats: List[str] = []
    lons: List[str] = []
    types: List[str] = []
    for row, node in enumerate(root.iter("node"), start=1):
        ntype = None
        for tag in node.iter("tag"):
            if tag.get("k") == "node_type":
                ntype = tag.get("v")
        for field, value in (("id", node.get("id")), ("lat", node.get("lat")), ("lon", node.get("lon")), ("node_type", ntype)):
            if value is None:
                raise DescentInputError("node lacks this attribute", file=path, row=row, field=field)
            spelling = NUMBER_TEXT if field in ("lat", "lon") else INTEGER_TEXT
            if not spelling.fullmatch(value):  # e.g. 1_80.0 or non-ASCII digits, which float() would read
                raise DescentInputError(f"not a plain decimal number: {value!r}", file=path, row=row, field=field)
        ids.append(node.get("id"))
        lats.append(node.get("lat"))
        lons.append(node.get("lon"))
        types.append(ntype)
    edge_ids = _read_ways(root, path)
    try:
        arrays = [np.asarray(ids, dtype=np.int64), np.asarray(lats, dtype=np.float64),
                  np.asarray(lons, dtype=np.float64), np.asarray(types, dtype=np.int64)]
    except ValueError as exc:
        raise DescentInputError(f"non-numeric node attribute ({exc})", file=path, field="id/lat/lon/node_type") from None
    return build_raw_graph(*arrays, edge_ids, source=path)


def _read_ways(root: ET.Element, path: Union[str, Path]) -> np.ndarray:
    pairs: List[List[str]] = []
    for row, way in enumerate(root.iter("way"), start=1):
        refs = [nd.get("ref") for nd in way.iter("nd")]
        if len(refs) < 2 or any(r is None for r in refs):
            raise DescentInputError("way needs at least two <nd ref=...>", file=path, row=row, field="nd ref")
        bad = next((r for r in refs if not INTEGER_TEXT.fullmatch(r)), None)
        if bad is not None:  # int() would read 1_000 as 1000 and non-ASCII digits as theirs
            raise DescentInputError(f"not a plain decimal integer: {bad!r}", file=path, row=row, field="nd ref")
        pairs.extend([refs[i], refs[i + 1]] for i in range(len(refs) - 1))
    try:
        return np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    except ValueError as exc:
        raise DescentInputError(f"non-numeric node reference ({exc})", file=path, field="nd ref") from None

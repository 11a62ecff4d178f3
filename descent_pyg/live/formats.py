"""JSON-lines input conventions of ``descent live``: ``traffic``, ``opensky`` and ``readsb``, and auto-detection.

One JSON object per line, one position report per object. The conventions differ in field names, units,
ground flags and emitter categories (docs/live.md has an example line of each):

- ``traffic`` (the `traffic` library's and the Amelia tools' names): ``timestamp``, ``icao24``, ``latitude``,
  ``longitude``, ``altitude`` ft, ``groundspeed`` kt, ``track`` deg, ``onground``, ``callsign``, ``category``
  (ADS-B emitter category; ``C1`` / ``C2`` are surface vehicles).
- ``opensky`` (OpenSky state vectors, REST or historical-database names): ``time_position`` (else
  ``last_contact``; database: ``lastposupdate``, else ``time``), ``icao24``, ``latitude`` / ``lat``,
  ``longitude`` / ``lon``, ``baro_altitude`` / ``baroaltitude`` m (else the geometric altitude),
  ``velocity`` m/s, ``true_track`` / ``heading`` deg, ``on_ground`` / ``onground``, ``callsign``, ``category``
  (integer; 17 emergency and 18 service surface vehicles, 19 / 20 obstacles are of unknown type).
- ``readsb`` (entries of readsb / dump1090's ``aircraft.json``): ``hex`` (a leading ``~`` marks a non-ICAO
  address), ``lat``, ``lon``, ``alt_baro`` ft or ``"ground"`` (else ``alt_geom``), ``gs`` kt, ``track`` deg,
  ``flight``, ``category``; time ``now - seen_pos`` (``now`` is the file's own field, copied into each entry),
  or ``timestamp``.

Timestamps are unix time in s, ms, µs or ns (told apart by magnitude), or ISO-8601 strings. A field that fails
is named in the :class:`~descent_pyg.live.feed.BadLine` detail.
"""

from __future__ import annotations

import datetime as dt
import json
import logging
from pathlib import Path
from typing import Any, Callable, Dict, Mapping, Optional, Sequence

from descent_pyg.core.airports import Airport
from descent_pyg.live.feed import BadLine, CsvParser, Report, check_ranges, number

log = logging.getLogger(__name__)

FORMATS = ("csv", "traffic", "opensky", "readsb")
ALIASES = {"adsb": "traffic"}
# Magnitude limits of unix time in s / ms / µs (1e11 s is the year 5138); above the last: ns.
UNIT_LIMITS = ((1e11, 1.0), (1e14, 1e-3), (1e17, 1e-6))
NS_SCALE = 1e-9
M_TO_FT = 1.0 / 0.3048
MPS_TO_KT = 3600.0 / 1852.0
EMITTER_VEHICLES = ("C1", "C2")  # ADS-B emitter categories of surface vehicles (emergency, service)
OPENSKY_VEHICLES = (17, 18)  # OpenSky state-vector categories: surface vehicle, emergency / service
OPENSKY_OBSTACLES = (19, 20)  # point / cluster obstacle
OPENSKY_KEYS = ("time_position", "last_contact", "baro_altitude", "true_track", "velocity", "on_ground",
                "lastposupdate", "baroaltitude", "geoaltitude")
TYPE_AIRCRAFT, TYPE_VEHICLE, TYPE_UNKNOWN = 0, 1, 2


def unix_seconds(value: Any, name: str) -> float:
    """Unix seconds of a timestamp in s, ms, µs or ns, or of an ISO-8601 string (UTC unless it says otherwise)."""
    if isinstance(value, str) and not value.strip().lstrip("-").replace(".", "", 1).isdigit():
        try:
            stamp = dt.datetime.fromisoformat(value.strip().replace("Z", "+00:00"))
        except ValueError:
            raise BadLine("malformed", f"field {name}: not a time: {value[:30]!r}") from None
        if stamp.tzinfo is None:
            stamp = stamp.replace(tzinfo=dt.timezone.utc)
        return stamp.timestamp()
    t = number(value, name)
    for limit, scale in UNIT_LIMITS:
        if abs(t) < limit:
            return t * scale
    return t * NS_SCALE


def _first(obj: Mapping[str, Any], names: Sequence[str]) -> Any:
    for key in names:
        if obj.get(key) is not None:
            return obj[key]
    return None


def _required(obj: Mapping[str, Any], names: Sequence[str]) -> Any:
    value = _first(obj, names)
    if value is None:
        raise BadLine("malformed", f"field {names[0]}: missing")
    return value


def _address(code: Any, name: str) -> str:
    if not isinstance(code, str):
        raise BadLine("unknown_agent", f"field {name}: not a hex string: {str(code)[:20]!r}")
    text = code.strip().lower().lstrip("~")
    try:
        int(text, 16)
    except ValueError:
        raise BadLine("unknown_agent", f"field {name}: not hex: {code[:20]!r}") from None
    if not 1 <= len(text) <= 6:
        raise BadLine("unknown_agent", f"field {name}: {len(text)} hex digits, expected 1-6")
    return text


def _callsign(value: Any) -> str:
    return value.strip().upper() if isinstance(value, str) else ""


def _object(text: str) -> Dict[str, Any]:
    try:
        obj = json.loads(text)
    except (ValueError, RecursionError):
        raise BadLine("malformed", "not JSON") from None
    if not isinstance(obj, dict):
        raise BadLine("malformed", "not a JSON object")
    return obj


def _kinematics(obj: Mapping[str, Any], ground: bool, fields: Sequence[Sequence[str]],
                scales: Sequence[float]) -> tuple:
    """(altitude ft, speed kt, track deg, velocity reported) from the fields named per quantity; on the ground a
    missing value is 0."""
    vals = []
    for names, scale in zip(fields, scales):
        raw = _first(obj, names)
        vals.append(0.0 if raw is None and ground else number(raw, names[0]) * scale)
    has_velocity = all(_first(obj, names) is not None for names in fields[1:])
    return vals[0], vals[1], vals[2] % 360.0, has_velocity


def _report(t: float, code: str, obj: Mapping[str, Any], lat_names: Sequence[str], lon_names: Sequence[str],
            kin: tuple, type_code: int, callsign: str, line: int, airport: Airport) -> Report:
    lat = number(_required(obj, lat_names), lat_names[0])
    lon = number(_required(obj, lon_names), lon_names[0])
    rep = Report(t, int(code, 16), lat, lon, kin[0], kin[1], kin[2], type_code, True, line, None, code, callsign, kin[3])
    return check_ranges(rep, airport)


class TrafficParser:
    """The ``traffic`` convention (ft, kt; module docstring)."""

    name = "traffic"

    def __init__(self, airport: Airport) -> None:
        self.airport = airport

    def parse(self, text: str, line: int) -> Optional[Report]:
        """The report of one line."""
        obj = _object(text)
        t = unix_seconds(_required(obj, ("timestamp",)), "timestamp")
        code = _address(_required(obj, ("icao24",)), "icao24")
        ground = obj.get("onground") is True
        kin = _kinematics(obj, ground, (("altitude",), ("groundspeed",), ("track",)), (1.0, 1.0, 1.0))
        category = str(obj.get("category") or "").upper()
        kind = TYPE_VEHICLE if category in EMITTER_VEHICLES else TYPE_AIRCRAFT
        return _report(t, code, obj, ("latitude",), ("longitude",), kin, kind, _callsign(obj.get("callsign")), line,
                       self.airport)


class OpenSkyParser:
    """OpenSky state vectors (m, m/s; module docstring)."""

    name = "opensky"

    def __init__(self, airport: Airport) -> None:
        self.airport = airport

    def parse(self, text: str, line: int) -> Optional[Report]:
        """The report of one line."""
        obj = _object(text)
        names = ("time_position", "lastposupdate", "last_contact", "time", "timestamp")
        t = unix_seconds(_required(obj, names), names[0])
        code = _address(_required(obj, ("icao24",)), "icao24")
        ground = _first(obj, ("on_ground", "onground")) is True
        kin = _kinematics(obj, ground, (("baro_altitude", "baroaltitude", "geo_altitude", "geoaltitude"),
                                        ("velocity",), ("true_track", "heading")), (M_TO_FT, MPS_TO_KT, 1.0))
        category = obj.get("category")
        kind = TYPE_AIRCRAFT
        if isinstance(category, (int, float)) and not isinstance(category, bool):
            kind = TYPE_VEHICLE if int(category) in OPENSKY_VEHICLES else (
                TYPE_UNKNOWN if int(category) in OPENSKY_OBSTACLES else TYPE_AIRCRAFT)
        return _report(t, code, obj, ("latitude", "lat"), ("longitude", "lon"), kin, kind,
                       _callsign(obj.get("callsign")), line, self.airport)


class ReadsbParser:
    """Entries of readsb's ``aircraft.json`` (ft, kt; module docstring)."""

    name = "readsb"

    def __init__(self, airport: Airport) -> None:
        self.airport = airport

    def parse(self, text: str, line: int) -> Optional[Report]:
        """The report of one line."""
        obj = _object(text)
        if obj.get("timestamp") is not None:
            t = unix_seconds(obj["timestamp"], "timestamp")
        else:
            t = unix_seconds(_required(obj, ("now",)), "now") - number(obj.get("seen_pos", 0.0), "seen_pos")
        code = _address(_required(obj, ("hex",)), "hex")
        baro = obj.get("alt_baro")
        ground = baro == "ground"
        alt_names = ("alt_geom",) if isinstance(baro, str) else ("alt_baro", "alt_geom")
        kin = _kinematics(obj, ground, (alt_names, ("gs",), ("track", "true_heading")), (1.0, 1.0, 1.0))
        if ground:
            kin = (0.0,) + kin[1:]
        category = str(obj.get("category") or "").upper()
        kind = TYPE_VEHICLE if category in EMITTER_VEHICLES else TYPE_AIRCRAFT
        return _report(t, code, obj, ("lat",), ("lon",), kin, kind, _callsign(obj.get("flight")), line, self.airport)


JSON_PARSERS: Dict[str, Callable[[Airport], Any]] = {"traffic": TrafficParser, "opensky": OpenSkyParser,
                                                    "readsb": ReadsbParser}


def json_convention(obj: Mapping[str, Any]) -> str:
    """The convention a JSON object's keys name: ``readsb`` (``hex``), ``opensky`` (any OpenSky-only key) or
    ``traffic``."""
    if "hex" in obj:
        return "readsb"
    if any(k in obj for k in OPENSKY_KEYS):
        return "opensky"
    return "traffic"


class AutoJsonParser:
    """Picks the JSON convention from the keys of the first line that is a JSON object, then keeps it."""

    def __init__(self, airport: Airport) -> None:
        self.airport = airport
        self.inner: Optional[Any] = None

    @property
    def name(self) -> str:
        return self.inner.name if self.inner is not None else "json"

    def parse(self, text: str, line: int) -> Optional[Report]:
        """The report of one line (the first object decides the convention)."""
        if self.inner is None:
            obj = _object(text)
            self.inner = JSON_PARSERS[json_convention(obj)](self.airport)
            log.info("feed: JSON lines in the %s convention (from the keys of line %d)", self.inner.name, line)
        return self.inner.parse(text, line)


def make_parser(fmt: str, first_line: str, airport: Airport, source: Optional[Path] = None,
                csv_start: Optional[float] = None) -> Any:
    """The parser of ``fmt`` (``auto``: CSV unless the first non-blank line is a JSON object).

    Raises:
        ValueError: an unknown format name.
    """
    fmt = ALIASES.get(fmt, fmt)
    if fmt == "auto":
        if not first_line.lstrip().startswith("{"):
            return CsvParser(airport, source, csv_start)
        return AutoJsonParser(airport)
    if fmt == "csv":
        return CsvParser(airport, source, csv_start)
    if fmt not in JSON_PARSERS:
        raise ValueError(f"unknown feed format {fmt!r}; expected auto or one of {FORMATS}")
    return JSON_PARSERS[fmt](airport)

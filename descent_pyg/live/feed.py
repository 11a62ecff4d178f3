"""Feed reports, the Amelia CSV row parser and the bad-input ledger.

A parser turns one text line into a :class:`Report` or raises :class:`BadLine` naming the kind of
damage and the field that failed; it never raises anything else (the JSON conventions are in
:mod:`descent_pyg.live.formats`). :class:`FeedStats` counts every bad line by kind and logs, once per
minute of feed time, one line per kind with the count, the first offending line and why it failed.
"""

from __future__ import annotations

import csv
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, Mapping, Optional, Sequence, Tuple

import numpy as np

from descent_pyg.core.airports import Airport
from descent_pyg.core.limits import MAX_SPEED_KT
from descent_pyg.data.amelia_csv import COLUMNS, INTERP_INT, INTERP_ORG, KNOWN_TYPES, parse_track_name
from descent_pyg.core.errors import DescentInputError

log = logging.getLogger(__name__)

# Kinds of bad input, in the order they are checked.
BAD_KINDS = ("bad_header", "malformed", "unknown_agent", "out_of_range", "above_ceiling", "outside_fence",
             "implausible_time", "late", "duplicate", "out_of_order", "position_jump", "truncated")
LOG_PERIOD_S = 60.0
SNIPPET = 80


class BadLine(Exception):
    """A feed line that cannot be used; ``kind`` is one of :data:`BAD_KINDS`, ``detail`` names the field and why."""

    def __init__(self, kind: str, detail: str = "") -> None:
        super().__init__(f"{kind}: {detail}")
        self.kind, self.detail = kind, detail


@dataclass
class Report:
    """One position report.

    Attributes:
        t: time, s (unix seconds, or the CSV's Frame plus the window start in its file name).
        agent: track id (Amelia ``ID``; ``int(icao24, 16)`` for ADS-B).
        lat, lon: degrees WGS84; alt_ft: feet; speed_kt: knots; heading_deg: degrees from north.
        type_code: Amelia Type (0 aircraft, 1 vehicle, 2 unknown).
        org: an original report (``[ORG]``); ``False`` for a CSV row flagged ``[INT]``.
        line: 1-based line number in the feed.
        xy_km: Amelia ``(x, y)`` km when the row carries them (CSV), else ``None`` (computed from lat/lon).
        icao24: the transponder address as given (lower-case hex; empty for CSV rows).
        callsign: the flight identification, stripped (empty when the report has none).
        has_velocity: ``speed_kt`` / ``heading_deg`` were reported (not defaulted for a report on the ground).
    """

    t: float
    agent: int
    lat: float
    lon: float
    alt_ft: float
    speed_kt: float
    heading_deg: float
    type_code: int
    org: bool = True
    line: int = 0
    xy_km: Optional[Tuple[float, float]] = None
    icao24: str = ""
    callsign: str = ""
    has_velocity: bool = True


def number(text: Any, name: str) -> float:
    """``text`` as a finite float (raises :class:`BadLine` naming the field ``name``)."""
    if text is None:
        raise BadLine("malformed", f"field {name}: missing")
    if isinstance(text, bool):
        raise BadLine("malformed", f"field {name}: a boolean, not a number")
    try:
        value = float(text)
    except (TypeError, ValueError, OverflowError):
        raise BadLine("malformed", f"field {name}: not a number: {str(text)[:20]!r}") from None
    if not math.isfinite(value):
        raise BadLine("out_of_range", f"field {name}: not finite")
    return value


def check_ranges(rep: Report, airport: Airport) -> Report:
    """Range and ceiling checks shared by both formats (Amelia keeps rows below ``max_alt``); the fence is
    tested per chunk of lines (:func:`inside_fence`)."""
    if abs(rep.lat) > 90 or abs(rep.lon) > 180:
        raise BadLine("out_of_range", f"field latitude/longitude: {rep.lat}, {rep.lon} out of range")
    if not 0.0 <= rep.speed_kt <= MAX_SPEED_KT:
        raise BadLine("out_of_range", f"field speed: {rep.speed_kt:.1f} kt out of [0, {MAX_SPEED_KT:.0f}]")
    if rep.type_code not in KNOWN_TYPES:
        raise BadLine("out_of_range", f"field type: {rep.type_code} unknown")
    if rep.alt_ft >= airport.max_alt_ft:
        raise BadLine("above_ceiling", f"field altitude: {rep.alt_ft:.0f} ft >= {airport.max_alt_ft:.0f} ft")
    return rep


def inside_fence(reports: Sequence[Report], airport: Airport) -> np.ndarray:
    """``[R]`` bool: each report inside the airport fence (one vectorised test for a chunk of lines)."""
    if not reports:
        return np.zeros(0, dtype=bool)
    return airport.inside_fence(np.array([r.lat for r in reports]), np.array([r.lon for r in reports]))


class CsvParser:
    """Amelia CSV rows (:data:`~descent_pyg.data.amelia_csv.COLUMNS`), header first.

    A missing or damaged header is counted once (``bad_header``); rows are then read in the standard
    column order. Time is ``Frame`` plus the window start: ``start`` when given, else the one of an Amelia
    file name (0 otherwise, e.g. for standard input).
    """

    def __init__(self, airport: Airport, source: Optional[Path] = None, start: Optional[float] = None) -> None:
        self.airport = airport
        self.base = 0.0 if start is None else float(start)
        self.expect_header = True
        if source is not None and start is None:
            try:
                self.base = parse_track_name(source)[1]
            except DescentInputError:
                self.base = 0

    def parse(self, text: str, line: int) -> Optional[Report]:
        """The report of one line (``None`` for the header)."""
        try:
            cells = next(csv.reader([text]), [])
        except csv.Error:  # NUL bytes, a carriage return inside a field
            raise BadLine("malformed", "not a CSV row") from None
        if self.expect_header:
            self.expect_header = False
            if [c.strip() for c in cells] == list(COLUMNS):
                return None
            if len(cells) != len(COLUMNS) or not cells[0].strip().lstrip("-").isdigit():
                raise BadLine("bad_header", "first line is not the Amelia CSV header")
        if len(cells) != len(COLUMNS):
            raise BadLine("malformed", f"{len(cells)} fields, expected {len(COLUMNS)}")
        row = dict(zip(COLUMNS, (c.strip() for c in cells)))
        try:
            agent = int(row["ID"])
        except ValueError:
            raise BadLine("unknown_agent", f"field ID: {row['ID'][:20]!r}") from None
        frame = number(row["Frame"], "Frame")
        vals = {k: number(row[k], k) for k in ("Altitude", "Speed", "Heading", "Lat", "Lon", "Type", "x", "y")}
        if row["Interp"] not in (INTERP_ORG, INTERP_INT) or vals["Type"] != math.trunc(vals["Type"]):
            raise BadLine("out_of_range", f"field Interp / Type: {row['Interp'][:10]!r} / {vals['Type']}")
        rep = Report(self.base + frame, agent, vals["Lat"], vals["Lon"], vals["Altitude"], vals["Speed"], vals["Heading"],
                     int(vals["Type"]), row["Interp"] == INTERP_ORG, line, (vals["x"], vals["y"]))
        return check_ranges(rep, self.airport)


@dataclass
class FeedStats:
    """Bad lines by kind: totals, plus per log period the count and first offending line."""

    total: Dict[str, int] = field(default_factory=dict)
    period: Dict[str, int] = field(default_factory=dict)
    first: Dict[str, Tuple[int, str, str]] = field(default_factory=dict)
    accepted: int = 0
    headers: int = 0
    lines: int = 0
    period_start: Optional[float] = None

    def bad(self, kind: str, line: int, text: str, detail: str = "") -> None:
        """Count one bad line (``detail``: the field that failed and why)."""
        self.total[kind] = self.total.get(kind, 0) + 1
        self.period[kind] = self.period.get(kind, 0) + 1
        self.first.setdefault(kind, (line, text[:SNIPPET], detail))

    def tick(self, now: float, period: float = LOG_PERIOD_S) -> None:
        """Log the period's counts once ``period`` seconds of feed time have passed since it began."""
        if self.period_start is None:
            self.period_start = now
        elif now - self.period_start >= period:
            self.flush()
            self.period_start = now

    def flush(self) -> None:
        """Log one line per bad-input kind seen in this period, then start a new period."""
        for kind in BAD_KINDS:
            if self.period.get(kind):
                line, text, detail = self.first[kind]
                log.warning("feed: %d %s line(s) in the last period, first at line %d (%s): %r", self.period[kind], kind,
                            line, detail or kind, text)
        self.period, self.first = {}, {}

    def summary(self) -> Mapping[str, Any]:
        """Lines read, accepted and bad by kind."""
        return {"lines": self.lines, "accepted": self.accepted, "bad": dict(sorted(self.total.items()))}

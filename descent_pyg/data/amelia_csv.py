"""Reader for Amelia raw trajectory CSVs (``raw_trajectories/<icao>/*.csv``, docs/format.md §1).

A file is parsed once into dense per-agent arrays (:class:`TrackFile`); scenes are windows over it.
Damaged rows are dropped and counted by reason (never silently), each reason logged with its first row
and field: cells that are not plain decimal numbers (``1_000``, ``0x1p3`` and non-ASCII digits are
refused although Python's ``float`` takes some of them), non-finite values, and values outside the
plausible range of their column (:func:`~descent_pyg.core.limits.plausible_ranges`). A broken header, a
bad file name or a file without any valid row raises :class:`~descent_pyg.core.errors.DescentInputError`.
"""

from __future__ import annotations

import csv
import io
import logging
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from descent_pyg.core.airports import AIRPORTS, get_airport
from descent_pyg.core.errors import DescentInputError
from descent_pyg.core.keys import SEQ_FIELDS
from descent_pyg.core.limits import limits_path, plausible_ranges, read_limits
from descent_pyg.core.number_text import NUMBER_TEXT

log = logging.getLogger(__name__)

COLUMNS = ("Frame", "ID", "Altitude", "Speed", "Heading", "Lat", "Lon", "Range", "Bearing", "Type", "Interp", "x", "y")
# Amelia's scene feature order (SEQ_IDX, D = 9); z = normalised altitude.
SPEED, HEADING, LAT, LON, RANGE, BEARING, X, Y, Z = range(9)
# Angle features: index -> (period, low end, low end included): Heading in [0, 360) degrees, Bearing in
# (-pi, pi] radians (docs/format.md §1.2).
ANGLE_COLUMNS = {HEADING: (360.0, 0.0, True), BEARING: (2 * np.pi, -np.pi, False)}
FLOAT_COLUMNS = ("Altitude", "Speed", "Heading", "Lat", "Lon", "Range", "Bearing", "Type", "x", "y")
INTERP_ORG, INTERP_INT = "[ORG]", "[INT]"
KNOWN_TYPES = (0, 1, 2)
# Drop reason of a value outside its column's plausible range, in column (= checking) order.
RANGE_REASONS = {"Frame": "frame_range", "ID": "id_range", "Altitude": "altitude_range", "Speed": "speed_range",
                 "Heading": "heading_range", "Lat": "lat_range", "Lon": "lon_range", "Range": "distance_range",
                 "Bearing": "bearing_range", "x": "x_range", "y": "y_range"}
# Reasons a row can be dropped, in the order they are checked.
DROP_REASONS = ("field_count", "non_numeric", "non_finite", *RANGE_REASONS.values(), "bad_type", "bad_interp",
                "duplicate", "non_monotonic")


@dataclass
class TrackFile:
    """One raw trajectory CSV stored once as dense arrays.

    Attributes:
        path: the CSV file.
        icao: upper-case airport code (first ``_`` field of the stem).
        unix_start: window start, UTC unix seconds (last ``_`` field of the stem).
        frames: ``[T]`` unique Frame values, in file order.
        agent_ids: ``[N]`` track IDs, ascending (as ``np.unique`` gives them).
        agent_type: ``[N]`` int Type of each agent's first valid row.
        present: ``[N, T]`` bool, the agent has a row at that frame.
        org: ``[N, T]`` bool, that row is ``[ORG]`` (an original report).
        aircraft_row: ``[N, T]`` bool, that row has ``Type == 0`` (scene rule "at least one aircraft").
        values: ``[N, T, 9]`` float64 in :data:`SEQ_FIELDS` order; NaN where absent.
        num_rows: valid rows kept.
        dropped: rows dropped, by reason (see :data:`DROP_REASONS`).
    """

    path: Path
    icao: str
    unix_start: int
    frames: np.ndarray
    agent_ids: np.ndarray
    agent_type: np.ndarray
    present: np.ndarray
    org: np.ndarray
    aircraft_row: np.ndarray
    values: np.ndarray
    num_rows: int
    dropped: Dict[str, int] = field(default_factory=dict)

    @property
    def stem(self) -> str:
        return self.path.stem

    @property
    def num_agents(self) -> int:
        return int(self.agent_ids.shape[0])

    @property
    def num_frames(self) -> int:
        return int(self.frames.shape[0])


def parse_track_name(path: Path) -> Tuple[str, int]:
    """ICAO and window-start unix time from ``ICAO_count_unix.csv`` or ``ICAO_fence_count_unix.csv``."""
    parts = Path(path).stem.split("_")
    icao = parts[0].upper()
    if len(parts) not in (3, 4) or len(icao) != 4 or not icao.isalnum() or not all(p.isdigit() for p in parts[1:]):
        raise DescentInputError("file name must be ICAO_count_unix.csv or ICAO_fence_count_unix.csv", file=path)
    if icao not in AIRPORTS:
        raise DescentInputError(f"unknown airport '{icao}' in the file name; known: {', '.join(AIRPORTS)}", file=path)
    return icao, int(parts[-1])


def list_track_files(data_root: Path, icao: str) -> List[Path]:
    """``<root>/raw_trajectories/<icao>/*.csv`` in natural order; raises when there are none."""
    folder = Path(data_root) / "raw_trajectories" / icao.lower()
    paths = sorted(folder.glob("*.csv"), key=lambda p: natural_key(p.stem))
    if not paths:
        raise DescentInputError("no trajectory CSVs found", file=folder)
    return paths


def natural_key(text: str) -> List[Any]:
    """Sort key treating digit runs as numbers (``natsort``'s default order for our names)."""
    return [int(tok) if tok.isdigit() else tok for tok in re.split(r"(\d+)", text)]


def airport_limits(data_root: Path, icao: str) -> Optional[Dict[str, Any]]:
    """limits.json of the airport, or ``None`` (logged) when the data root has none."""
    path = limits_path(Path(data_root), icao)
    if not path.is_file():
        log.warning("%s missing: altitude normalised with the registry ceiling", path)
        return None
    return read_limits(path)


def altitude_bounds(limits: Optional[Mapping[str, Any]], icao: str) -> Tuple[float, float]:
    """``(min, max)`` used to normalise altitude: ``limits.Altitude``; without limits ``(0, max_alt_ft)``."""
    if limits is not None:
        alt = limits["limits"]["Altitude"]
        return float(alt["min"]), float(alt["max"])
    log.info("no limits.json for %s: normalising altitude with [0, max_alt_ft] from the airport registry", icao)
    return 0.0, float(get_airport(icao).max_alt_ft)


def read_track_file(path: Path, limits: Optional[Mapping[str, Any]] = None) -> TrackFile:
    """Parse and validate one Amelia CSV.

    Args:
        path: ``<ICAO>_[<fence>_]<count>_<unix>.csv``.
        limits: the airport's limits.json content (for z); ``None`` falls back to ``[0, max_alt_ft]``.

    Returns:
        The file as a :class:`TrackFile` (shapes documented there).
    """
    path = Path(path)
    icao, unix_start = parse_track_name(path)
    header, rows = _read_rows(path)
    _check_header(path, header)
    cols, keep = _parse_columns(path, rows, plausible_ranges(get_airport(icao)))
    z_min, z_max = altitude_bounds(limits, icao)
    return _densify(path, icao, unix_start, cols, keep, (z_min, z_max))


def _read_rows(path: Path) -> Tuple[List[str], List[List[str]]]:
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise DescentInputError("file not found", file=path) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DescentInputError(f"cannot read ({exc})", file=path) from None
    rows = list(csv.reader(io.StringIO(text)))
    if not rows:
        raise DescentInputError("empty file (header required)", file=path, row=0)
    return [h.strip() for h in rows[0]], [r for r in rows[1:] if r]


def _check_header(path: Path, header: List[str]) -> None:
    for i, name in enumerate(COLUMNS):
        got = header[i] if i < len(header) else None
        if got != name:
            raise DescentInputError(f"header column {i} must be '{name}', got {got!r}", file=path, row=0,
                                    field=name if got is None or got in COLUMNS else got)
    if len(header) > len(COLUMNS):
        raise DescentInputError(f"unexpected extra column(s) {header[len(COLUMNS):]}", file=path, row=0,
                                field=header[len(COLUMNS)])


class _Drops:
    """Collects dropped rows by reason, remembering the first row number and field of each."""

    def __init__(self, path: Path, n: int) -> None:
        self.path, self.keep = path, np.ones(n, dtype=bool)
        self.counts: Dict[str, int] = {}
        self.first: Dict[str, Tuple[int, str]] = {}

    def drop(self, reason: str, bad: np.ndarray, field_name: str) -> None:
        new = bad & self.keep
        n = int(new.sum())
        if n:
            self.counts[reason] = self.counts.get(reason, 0) + n
            row = int(np.flatnonzero(new)[0]) + 1
            if reason not in self.first or row < self.first[reason][0]:
                self.first[reason] = (row, field_name)
            self.keep &= ~new

    def report(self) -> None:
        for reason, n in self.counts.items():
            row, fld = self.first[reason]
            log.warning("%s: dropped %d row(s) (%s), first at row %d field '%s'", self.path, n, reason, row, fld)


def _to_numbers(values: Sequence[str], dtype: type, drops: _Drops, name: str) -> np.ndarray:
    """String column -> numbers; falls back to a per-item parse (marking bad items) only when needed.

    The fast path runs only on ASCII text without ``_``, where Python's ``int``/``float`` accept nothing
    beyond :data:`NUMBER_TEXT` except hex-like words, which they reject; the per-item parse checks each item.
    """
    conv = int if dtype is np.int64 else float
    joined = "".join(values)
    if joined.isascii() and "_" not in joined:
        try:
            return np.fromiter(map(conv, values), dtype=dtype, count=len(values))
        except (ValueError, OverflowError):
            pass
    out = np.zeros(len(values), dtype=dtype)
    bad = np.zeros(len(values), dtype=bool)
    for i, text in enumerate(values):
        try:
            if not NUMBER_TEXT.fullmatch(text):
                raise ValueError(text)
            out[i] = int(float(text)) if dtype is np.int64 else float(text)
        except (ValueError, OverflowError):
            bad[i] = True
    drops.drop("non_numeric", bad, name)
    return out


def _parse_columns(path: Path, rows: List[List[str]],
                   ranges: Mapping[str, Tuple[float, float]]) -> Tuple[Dict[str, np.ndarray], np.ndarray]:
    n = len(rows)
    drops = _Drops(path, n)
    width = np.fromiter((len(r) for r in rows), dtype=np.int64, count=n)
    drops.drop("field_count", width != len(COLUMNS), "Frame")
    ok_rows = rows if drops.keep.all() else [r if len(r) == len(COLUMNS) else [""] * len(COLUMNS) for r in rows]
    raw = list(zip(*ok_rows)) if n else [()] * len(COLUMNS)
    cols: Dict[str, np.ndarray] = {}
    for j, name in enumerate(COLUMNS):
        if name == "Interp":
            flags = [text.strip() for text in raw[j]]
            cols["_org"] = np.fromiter((f == INTERP_ORG for f in flags), dtype=bool, count=n)
            cols["_int"] = np.fromiter((f == INTERP_INT for f in flags), dtype=bool, count=n)
        elif name in ("Frame", "ID"):
            cols[name] = _to_numbers(list(raw[j]), np.int64, drops, name)
        else:
            cols[name] = _to_numbers(list(raw[j]), np.float64, drops, name)
    for name in FLOAT_COLUMNS:
        drops.drop("non_finite", ~np.isfinite(cols[name]), name)
    for name, reason in RANGE_REASONS.items():
        lo, hi = ranges[name]
        drops.drop(reason, (cols[name] < lo) | (cols[name] > hi), name)
    type_code = np.trunc(np.where(np.isfinite(cols["Type"]), cols["Type"], -1))
    drops.drop("bad_type", (cols["Type"] < 0) | ~np.isin(type_code, KNOWN_TYPES), "Type")
    drops.drop("bad_interp", ~(cols["_org"] | cols["_int"]), "Interp")
    _drop_order(cols, drops)
    drops.report()
    if not drops.keep.any():
        raise DescentInputError("no valid data rows", file=path, row=1 if n else None, field="Frame")
    cols["_drops"] = drops.counts  # type: ignore[assignment]
    return cols, drops.keep


def _drop_order(cols: Dict[str, np.ndarray], drops: _Drops) -> None:
    """Duplicate (Frame, ID) rows and frames going backwards within an agent (file order kept)."""
    idx = np.flatnonzero(drops.keep)
    if idx.size == 0:
        return
    ids, frames = cols["ID"][idx], cols["Frame"][idx]
    order = np.argsort(ids, kind="stable")
    sid, sfr = ids[order], frames[order]
    span = int(sfr.max() - sfr.min()) + 2
    _, group = np.unique(sid, return_inverse=True)
    key = (sfr - sfr.min() + 1) + group.astype(np.int64) * span
    prev = np.empty_like(key)
    prev[0] = -1
    prev[1:] = np.maximum.accumulate(key)[:-1]
    first = np.ones(len(key), dtype=bool)
    first[1:] = group[1:] != group[:-1]
    prev[first] = -1
    for reason, bad_sorted in (("duplicate", key == prev), ("non_monotonic", key < prev)):
        bad = np.zeros(len(drops.keep), dtype=bool)
        bad[idx[order[bad_sorted]]] = True
        drops.drop(reason, bad, "Frame")


def _densify(path: Path, icao: str, unix_start: int, cols: Dict[str, Any], keep: np.ndarray,
             z_bounds: Tuple[float, float]) -> TrackFile:
    dropped = cols.pop("_drops")
    c = {k: v[keep] for k, v in cols.items()}
    frames, first_pos, t_idx = np.unique(c["Frame"], return_index=True, return_inverse=True)
    file_order = np.argsort(first_pos, kind="stable")
    rank = np.empty_like(file_order)
    rank[file_order] = np.arange(len(file_order))
    t_idx = rank[t_idx]
    agent_ids, a_first, a_idx = np.unique(c["ID"], return_index=True, return_inverse=True)
    n_agents, n_frames = len(agent_ids), len(frames)
    present = np.zeros((n_agents, n_frames), dtype=bool)
    present[a_idx, t_idx] = True
    org = np.zeros_like(present)
    org[a_idx, t_idx] = c["_org"]
    aircraft = np.zeros_like(present)
    aircraft[a_idx, t_idx] = c["Type"] == 0  # Amelia tests ``Type == 0`` on rows (exact)
    z_min, z_max = z_bounds
    values = np.full((n_agents, n_frames, len(SEQ_FIELDS)), np.nan)
    stacked = np.stack([c[name] for name in SEQ_FIELDS[:-1]] + [(c["Altitude"] - z_min) / (z_max - z_min)], axis=-1)
    values[a_idx, t_idx] = stacked
    return TrackFile(path=path, icao=icao, unix_start=unix_start, frames=frames[file_order],
                     agent_ids=agent_ids, agent_type=np.trunc(c["Type"][a_first]).astype(np.int64),
                     present=present, org=org, aircraft_row=aircraft, values=values,
                     num_rows=int(keep.sum()), dropped=dict(dropped))

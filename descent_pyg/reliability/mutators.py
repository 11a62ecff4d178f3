"""Mutators: each turns the bytes of a valid seed file into a damaged variant and says what to expect.

A mutator is ``f(data, rng) -> Mutation``. ``Mutation.expect`` is what the oracle in
:mod:`descent_pyg.reliability.fuzz` checks besides "loads or raises DescentInputError naming the file":
``error`` (must raise), ``drops`` (exact dropped-row counts by reason, CSV), ``values`` (cells the
reader must return unchanged, CSV), ``name`` (a replacement file name).
"""

from __future__ import annotations

import csv
import functools
import io
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Tuple

import numpy as np

from descent_pyg.core.airports import get_airport
from descent_pyg.core.limits import plausible_ranges
from descent_pyg.data.amelia_csv import COLUMNS
from descent_pyg.reliability.kinds import SEED_AIRPORT

GARBAGE_TOKENS = ("nan", "NaN", "inf", "-inf", "", "abc", "1e400", "0x1F", "--", "None")
NUMERIC_VALUE_COLUMNS = ("Altitude", "Speed", "Heading", "Lat", "Lon", "Range", "Bearing", "x", "y")
# (column, bad text, drop reason) for values the CSV reader must reject row by row.
BAD_CELLS = (("Speed", "1000000", "speed_range"), ("Speed", "-5", "speed_range"), ("Lat", "95", "lat_range"),
             ("Lat", "-90.5", "lat_range"), ("Lon", "200", "lon_range"), ("Type", "7", "bad_type"),
             ("Type", "-1", "bad_type"), ("Interp", "[XYZ]", "bad_interp"), ("Interp", "", "bad_interp"),
             ("Altitude", "nan", "non_finite"), ("x", "inf", "non_finite"), ("Heading", "-inf", "non_finite"),
             ("Frame", "abc", "non_numeric"), ("ID", "", "non_numeric"), ("Frame", "nan", "non_numeric"),
             ("ID", "inf", "non_numeric"), ("Lat", "12..5", "non_numeric"), ("y", "0x1F", "non_numeric"))
GOOD_MARGIN = 1e-6  # valid replacements stay this far inside the plausible range (6-decimal rounding)


@functools.lru_cache(maxsize=1)
def seed_ranges() -> Dict[str, Tuple[float, float]]:
    """Plausible value ranges of the seed CSV's airport (what the reader accepts per column)."""
    return plausible_ranges(get_airport(SEED_AIRPORT))


def good_range(col: str) -> Tuple[float, float]:
    """Range of valid replacements of ``col`` (the reader must keep the row and return the value exactly)."""
    lo, hi = seed_ranges()[col]
    return lo + GOOD_MARGIN, hi - GOOD_MARGIN


@dataclass
class Mutation:
    """A mutated file and what the oracle must see when it is read."""

    data: bytes
    expect: Dict[str, Any] = field(default_factory=dict)


Mutator = Callable[[bytes, np.random.Generator], Mutation]


# ------------------------------------------------------------------------------------ generic bytes
def truncate(data: bytes, rng: np.random.Generator) -> Mutation:
    return Mutation(data[: int(rng.integers(0, max(len(data), 1)))])


def empty(data: bytes, rng: np.random.Generator) -> Mutation:
    return Mutation(b"", {"error": True})


def garbage(data: bytes, rng: np.random.Generator) -> Mutation:
    return Mutation(rng.integers(0, 256, int(rng.integers(1, 4096)), dtype=np.uint8).tobytes())


def flip_bytes(data: bytes, rng: np.random.Generator) -> Mutation:
    buf = bytearray(data)
    for pos in rng.integers(0, len(buf), int(rng.integers(1, 9))):
        buf[pos] = int(rng.integers(0, 256))
    return Mutation(bytes(buf))


def splice_garbage(data: bytes, rng: np.random.Generator) -> Mutation:
    pos = int(rng.integers(0, len(data)))
    junk = rng.integers(0, 256, int(rng.integers(1, 64)), dtype=np.uint8).tobytes()
    return Mutation(data[:pos] + junk + data[pos:])


def duplicate_chunk(data: bytes, rng: np.random.Generator) -> Mutation:
    a = int(rng.integers(0, len(data)))
    b = min(len(data), a + int(rng.integers(1, 512)))
    return Mutation(data[:b] + data[a:b] + data[b:])


BYTE_MUTATORS: Tuple[Mutator, ...] = (truncate, empty, garbage, flip_bytes, splice_garbage, duplicate_chunk)


# ------------------------------------------------------------------------------------------- CSV
def _csv_rows(data: bytes) -> Tuple[List[str], List[List[str]]]:
    rows = list(csv.reader(io.StringIO(data.decode())))
    return rows[0], [r for r in rows[1:] if r]


def _csv_bytes(header: List[str], rows: List[List[str]]) -> bytes:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows([header] + rows)
    return buf.getvalue().encode()


def _pick_rows(rng: np.random.Generator, n: int) -> np.ndarray:
    return rng.choice(n, size=int(rng.integers(1, min(6, n) + 1)), replace=False)


def csv_bad_cells(data: bytes, rng: np.random.Generator) -> Mutation:
    """Damage one to five rows with a value the reader must drop for a known reason."""
    header, rows = _csv_rows(data)
    col, text, reason = BAD_CELLS[int(rng.integers(len(BAD_CELLS)))]
    picked = _pick_rows(rng, len(rows))
    for r in picked:
        rows[r][COLUMNS.index(col)] = text
    return Mutation(_csv_bytes(header, rows), {"drops": {reason: len(picked)}})


def csv_good_values(data: bytes, rng: np.random.Generator) -> Mutation:
    """Replace cells with other valid values; the reader must return exactly those values."""
    header, rows = _csv_rows(data)
    values = []
    for r in _pick_rows(rng, len(rows)):
        col = NUMERIC_VALUE_COLUMNS[int(rng.integers(len(NUMERIC_VALUE_COLUMNS)))]
        lo, hi = good_range(col)
        val = float(np.round(rng.uniform(lo, hi), 6))
        rows[r][COLUMNS.index(col)] = repr(val)
        values.append((int(rows[r][1]), int(rows[r][0]), col, val))
    return Mutation(_csv_bytes(header, rows), {"values": values, "drops": {}})


def csv_duplicate_rows(data: bytes, rng: np.random.Generator) -> Mutation:
    header, rows = _csv_rows(data)
    picked = sorted(_pick_rows(rng, len(rows)), reverse=True)
    for r in picked:
        rows.insert(r + 1, list(rows[r]))
    return Mutation(_csv_bytes(header, rows), {"drops": {"duplicate": len(picked)}})


def csv_move_row_to_end(data: bytes, rng: np.random.Generator) -> Mutation:
    """A row moved after its agent's later frames goes backwards in time: dropped as non-monotonic."""
    header, rows = _csv_rows(data)
    r = int(rng.integers(len(rows)))
    row = rows.pop(r)
    later = any(x[1] == row[1] and int(x[0]) > int(row[0]) for x in rows)
    rows.append(row)
    return Mutation(_csv_bytes(header, rows), {"drops": {"non_monotonic": 1} if later else {}})


def csv_short_rows(data: bytes, rng: np.random.Generator) -> Mutation:
    header, rows = _csv_rows(data)
    picked = _pick_rows(rng, len(rows))
    for r in picked:
        del rows[r][int(rng.integers(len(COLUMNS)))]
    return Mutation(_csv_bytes(header, rows), {"drops": {"field_count": len(picked)}})


def csv_header_damage(data: bytes, rng: np.random.Generator) -> Mutation:
    """Dropped, renamed, swapped or extra columns (data kept consistent): the header check must refuse."""
    header, rows = _csv_rows(data)
    kind = int(rng.integers(4))
    i, j = (int(v) for v in rng.choice(len(COLUMNS), 2, replace=False))
    for line in [header] + rows:
        if kind == 0:
            del line[i]
        elif kind == 1 and line is header:
            line[i] = line[i].lower() + "_renamed"
        elif kind == 2:
            line[i], line[j] = line[j], line[i]
        elif kind == 3:
            line.append("extra")
    return Mutation(_csv_bytes(header, rows), {"error": True})


def csv_header_only(data: bytes, rng: np.random.Generator) -> Mutation:
    return Mutation(data.split(b"\n", 1)[0] + b"\n", {"error": True})


def csv_shuffle_rows(data: bytes, rng: np.random.Generator) -> Mutation:
    header, rows = _csv_rows(data)
    rng.shuffle(rows)
    return Mutation(_csv_bytes(header, rows))


def csv_bad_name(data: bytes, rng: np.random.Generator) -> Mutation:
    """Unknown airport codes and malformed file names."""
    names = ("ZZZZ_1_1672574400.csv", "kmsy_1_1672574400.csv", "KMSY_x_1672574400.csv", "KMSY.csv",
             "KMS_1_1672574400.csv", "KMSY_1_2_3_4.csv", "QQ12_7_1672574400.csv")
    name = names[int(rng.integers(len(names)))]
    ok = name == "kmsy_1_1672574400.csv"
    return Mutation(data, {"name": name, **({} if ok else {"error": True})})


CSV_MUTATORS: Tuple[Mutator, ...] = (csv_bad_cells, csv_good_values, csv_duplicate_rows, csv_move_row_to_end,
                                     csv_short_rows, csv_header_damage, csv_header_only, csv_shuffle_rows,
                                     csv_bad_name)

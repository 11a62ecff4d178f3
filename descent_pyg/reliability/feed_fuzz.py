"""Fuzzing the live feed reader (``descent live``): ADS-B line mutators and the oracle (seed files:
:mod:`descent_pyg.reliability.feed_seeds`).

Kinds ``feed_csv`` (Amelia CSV rows) and ``feed_adsb`` (ADS-B JSON lines). The reader must never raise on
a bad line: a case passes when every non-blank line is accounted for (the header, an accepted report
or a bad line of a named kind) and the tracks hold only accepted reports, or when the reader refuses
the whole file with :class:`~descent_pyg.core.errors.DescentInputError` naming it because not one line
was usable.
"""

from __future__ import annotations

import functools
import json
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, Tuple

import numpy as np

from descent_pyg.live.session import scan_feed
from descent_pyg.reliability import mutators as mut
from descent_pyg.reliability.kinds import SEED_AIRPORT
from descent_pyg.reliability.mutators import GARBAGE_TOKENS, Mutation, Mutator

ADSB_FIELDS = ("timestamp", "icao24", "latitude", "longitude", "altitude", "groundspeed", "track")


class FeedOracleError(AssertionError):
    """The feed reader lost or invented a line."""


def _lines(data: bytes) -> List[str]:
    return data.decode("utf-8", errors="replace").split("\n")


def _join(lines: List[str]) -> bytes:
    return "\n".join(lines).encode()


def adsb_bad_values(data: bytes, rng: np.random.Generator) -> Mutation:
    """Fields replaced by garbage, nulls, out-of-range numbers or removed."""
    lines = _lines(data)
    for i in rng.integers(0, len(lines), int(rng.integers(1, 8))):
        try:
            obj = json.loads(lines[i])
        except ValueError:
            continue
        key = ADSB_FIELDS[int(rng.integers(len(ADSB_FIELDS)))]
        choice = int(rng.integers(4))
        if choice == 0:
            obj.pop(key, None)
        elif choice == 1:
            obj[key] = str(GARBAGE_TOKENS[int(rng.integers(len(GARBAGE_TOKENS)))])
        elif choice == 2:
            obj[key] = None
        else:
            obj[key] = float(rng.choice([1e9, -1e9, 95.0, -200.0, 1e400]))
        lines[i] = json.dumps(obj)
    return Mutation(_join(lines))


def adsb_time_damage(data: bytes, rng: np.random.Generator) -> Mutation:
    """Out-of-order, duplicated and millisecond timestamps, and lines of unknown agents."""
    lines = [ln for ln in _lines(data) if ln]
    n = len(lines)
    for _ in range(int(rng.integers(1, 6))):
        i, j = rng.integers(0, n, 2)
        op = int(rng.integers(4))
        if op == 0:
            lines[i], lines[j] = lines[j], lines[i]
        elif op == 1:
            lines.insert(int(j), lines[int(i)])
        elif op == 2:
            obj = json.loads(lines[i])
            obj["timestamp"] = obj["timestamp"] * 1000
            lines[i] = json.dumps(obj)
        else:
            obj = json.loads(lines[i])
            obj["icao24"] = str(rng.choice(["", "zzzzzz", "1234567", 42]))
            lines[i] = json.dumps(obj)
    return Mutation(_join(lines) + b"\n")


def adsb_not_objects(data: bytes, rng: np.random.Generator) -> Mutation:
    """Lines that are JSON but not objects, or deeply nested."""
    lines = _lines(data)
    for i in rng.integers(0, len(lines), int(rng.integers(1, 5))):
        lines[i] = str(rng.choice(["[1, 2]", "null", "\"text\"", "3.5", "[" * 5000 + "]" * 5000, "{\"a\": {\"b\": [}"]))
    return Mutation(_join(lines))


ADSB_MUTATORS = (adsb_bad_values, adsb_time_damage, adsb_not_objects)


def check_feed(loop: Any, data: bytes) -> None:
    """Every non-blank line is the header, an accepted report or a counted bad line."""
    lines = [ln.rstrip("\r") for ln in _lines(data)]
    total = sum(1 for ln in lines if ln.strip())
    st = loop.stats
    if st.lines != total:
        raise FeedOracleError(f"{total} non-blank lines but the reader saw {st.lines}")
    if st.accepted + st.headers + sum(st.total.values()) != st.lines:
        raise FeedOracleError(f"{st.lines} lines but accepted {st.accepted} + header {st.headers} + bad {st.total}")
    kept = sum(len(tr.secs) for tr in loop.store.tracks.values())
    if kept > st.accepted:
        raise FeedOracleError(f"tracks hold {kept} seconds from {st.accepted} accepted reports")


def _lenient(mutator: Mutator) -> Mutator:
    """The file reader's mutator without its expectations (the feed reader counts what the file reader refuses)."""
    @functools.wraps(mutator)
    def wrapped(data: bytes, rng: np.random.Generator) -> Mutation:
        m = mutator(data, rng)
        return Mutation(m.data, {k: v for k, v in m.expect.items() if k == "name"})
    return wrapped


def read_feed(path: Path, data: bytes, expect: Mapping[str, Any], ctx: Mapping[str, Any]) -> None:
    """Fuzz target: the feed reader over one mutated file, then the oracle."""
    check_feed(scan_feed(path, SEED_AIRPORT), data)


FEED_MUTATORS: Dict[str, Tuple[Mutator, ...]] = {
    "feed_csv": tuple(_lenient(m) for m in mut.CSV_MUTATORS + mut.BYTE_MUTATORS),
    "feed_adsb": ADSB_MUTATORS + tuple(_lenient(m) for m in mut.BYTE_MUTATORS),
}
FEED_TARGETS: Dict[str, Callable[[Path, bytes, Mapping[str, Any], Mapping[str, Any]], None]] = {
    "feed_csv": read_feed, "feed_adsb": read_feed,
}

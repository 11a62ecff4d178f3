"""Mutation fuzzer over every file the project reads.

Each case takes a valid seed file (:mod:`descent_pyg.reliability.seeds`), applies one mutator, writes the
result and reads it with the project's reader. A case **passes** when the reader either accepts the file
(and then every row is accounted for: ``num_rows + sum(dropped) == data rows``, the expected drop counts
match, and the values the mutator planted come back exactly) or raises
:class:`~descent_pyg.core.errors.DescentInputError` whose message names the file. Any other exception,
an accepted file the mutator marked as invalid, or a case running past its timeout is a **failure**.
Cases are reproducible: case ``i`` of seed ``s`` uses ``numpy.random.default_rng([s, i])``.
"""

from __future__ import annotations

import logging
import signal
import time
import traceback
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, Optional, Tuple

import numpy as np

from descent_pyg.core.airports import normalize_icao, parse_airports
from descent_pyg.core.config import load_config
from descent_pyg.core.errors import DescentInputError
from descent_pyg.core.limits import read_limits
from descent_pyg.data.amelia_csv import SEQ_FIELDS, TrackFile, altitude_bounds, read_track_file
from descent_pyg.maps.amelia_pkl import raw_graph_from_pkl
from descent_pyg.maps.osm import read_osm
from descent_pyg.reliability import formats
from descent_pyg.reliability import mutators as mut
from descent_pyg.reliability import nonfinite, values
from descent_pyg.reliability.feed_fuzz import FEED_MUTATORS, FEED_TARGETS
from descent_pyg.reliability.kinds import KINDS, SEED_AIRPORT
from descent_pyg.training.evaluate import model_from_checkpoint

log = logging.getLogger(__name__)

CASE_TIMEOUT_S = 5.0
_STRUCTURE: Dict[str, Tuple[mut.Mutator, ...]] = {
    "csv": mut.CSV_MUTATORS, "osm": formats.OSM_MUTATORS, "pkl": formats.PKL_MUTATORS,
    "limits": formats.LIMITS_MUTATORS, "yaml": formats.YAML_MUTATORS, "checkpoint": formats.CKPT_MUTATORS,
}
# Per kind: structure-aware, value-level, non-finite (config and checkpoint) and byte-level mutators.
MUTATORS: Dict[str, Tuple[mut.Mutator, ...]] = {
    kind: structure + values.VALUE_MUTATORS[kind] + nonfinite.NONFINITE_MUTATORS.get(kind, ()) + mut.BYTE_MUTATORS
    for kind, structure in _STRUCTURE.items()
}
MUTATORS.update(FEED_MUTATORS)


class CaseTimeout(Exception):
    """A case ran past its time limit."""


class OracleError(AssertionError):
    """A reader accepted a file but returned something other than what the file says."""


@dataclass
class FuzzReport:
    """Outcome counts and failures of a fuzz run."""

    cases: int = 0
    seconds: float = 0.0
    outcomes: Counter = field(default_factory=Counter)
    failures: List[Dict[str, Any]] = field(default_factory=list)

    def to_dict(self) -> Dict[str, Any]:
        by_kind: Dict[str, Dict[str, int]] = {}
        for (kind, name, outcome), n in sorted(self.outcomes.items()):
            by_kind.setdefault(kind, {}).setdefault(f"{name}:{outcome}", n)
        return {"cases": self.cases, "seconds": round(self.seconds, 2), "failures": len(self.failures),
                "outcomes": by_kind, "failure_details": self.failures}


# ----------------------------------------------------------------------------------------- oracles
def _data_rows(data: bytes) -> int:
    """Non-blank CSV records after the header (what the reader must account for)."""
    import csv
    import io
    rows = list(csv.reader(io.StringIO(data.decode())))
    return sum(1 for r in rows[1:] if r)


def check_track(tf: TrackFile, data: bytes, expect: Mapping[str, Any], limits: Optional[Mapping]) -> None:
    """Rows conserved, drops as expected, planted values returned exactly."""
    total = _data_rows(data)
    if tf.num_rows + sum(tf.dropped.values()) != total:
        raise OracleError(f"{total} data rows but kept {tf.num_rows} + dropped {tf.dropped}")
    if int(tf.present.sum()) != tf.num_rows:
        raise OracleError(f"{tf.num_rows} rows kept but {int(tf.present.sum())} cells present")
    if "drops" in expect and dict(tf.dropped) != dict(expect["drops"]):
        raise OracleError(f"dropped {tf.dropped}, expected {expect['drops']}")
    z_min, z_max = altitude_bounds(limits, tf.icao)
    for agent, frame, col, val in expect.get("values", ()):
        a = int(np.searchsorted(tf.agent_ids, agent))
        t = int(np.flatnonzero(tf.frames == frame)[0])
        got = tf.values[a, t, SEQ_FIELDS.index("z")] * (z_max - z_min) + z_min if col == "Altitude" \
            else tf.values[a, t, SEQ_FIELDS.index(col)]
        if not np.isclose(got, val, rtol=1e-12, atol=1e-9 if col == "Altitude" else 0.0):
            raise OracleError(f"agent {agent} frame {frame} {col}: file says {val}, reader returned {got}")


def _check_values(got: Mapping[str, Any], expect: Mapping[str, Any]) -> None:
    for key, val in expect.get("values", ()):
        if got[key] != val:
            raise OracleError(f"{key}: file says {val}, reader returned {got[key]}")


# ----------------------------------------------------------------------------------------- targets
def _read_csv(path: Path, data: bytes, expect: Mapping[str, Any], ctx: Mapping[str, Any]) -> None:
    limits = ctx["limits"] if ctx["case"] % 2 else None
    check_track(read_track_file(path, limits), data, expect, limits)


def _read_osm(path: Path, data: bytes, expect: Mapping[str, Any], ctx: Mapping[str, Any]) -> None:
    raw = read_osm(path)
    for attr, node_id, val in expect.get("values", ()):
        got = float(getattr(raw, attr)[np.searchsorted(raw.osm_id, node_id)])
        if got != val:
            raise OracleError(f"node {node_id} {attr}: file says {val}, reader returned {got}")


def _read_limits(path: Path, data: bytes, expect: Mapping[str, Any], ctx: Mapping[str, Any]) -> None:
    _check_values(read_limits(path), expect)


def _read_yaml(path: Path, data: bytes, expect: Mapping[str, Any], ctx: Mapping[str, Any]) -> None:
    cfg = load_config(path)
    parse_airports(cfg.data.airports)
    _check_values({"train.lr": cfg.train.lr}, expect)


def _read_pkl(path: Path, data: bytes, expect: Mapping[str, Any], ctx: Mapping[str, Any]) -> None:
    raw_graph_from_pkl(path)


def _read_ckpt(path: Path, data: bytes, expect: Mapping[str, Any], ctx: Mapping[str, Any]) -> None:
    model_from_checkpoint(path)


TARGETS: Dict[str, Callable[[Path, bytes, Mapping[str, Any], Mapping[str, Any]], None]] = {
    "csv": _read_csv, "osm": _read_osm, "pkl": _read_pkl, "limits": _read_limits, "yaml": _read_yaml,
    "checkpoint": _read_ckpt,
}
TARGETS.update(FEED_TARGETS)


# ------------------------------------------------------------------------------------------ runner
def _alarm(signum: int, frame: Any) -> None:
    raise CaseTimeout("case ran past its time limit")


def _fuzz_icao(rng: np.random.Generator) -> Tuple[str, Optional[str]]:
    """Random airport codes: registry codes (any case/spacing) are accepted, everything else refused."""
    letters = "ABCKLMNPQSWXYZ0123456789 -_"
    code = "".join(letters[i] for i in rng.integers(0, len(letters), int(rng.integers(0, 7))))
    if rng.random() < 0.3:
        code = f"  {SEED_AIRPORT.lower()} "
    try:
        got = normalize_icao(code)
    except DescentInputError:
        return "error", None
    if got != code.strip().upper():
        return "failure", f"normalize_icao({code!r}) returned {got!r}"
    return "loaded", None


def run_case(kind: str, seeds: Mapping[str, Path], work: Path, case: int, seed: int,
             ctx: Mapping[str, Any]) -> Tuple[str, str, Optional[str]]:
    """One case: ``(mutator name, outcome, failure text)``; outcome is ``loaded``, ``error`` or ``failure``."""
    rng = np.random.default_rng([seed, case])
    if kind == "icao":
        outcome, text = _fuzz_icao(rng)
        return "codes", outcome, text
    seed_path = Path(seeds[kind])
    mutator = MUTATORS[kind][int(rng.integers(len(MUTATORS[kind])))]
    m = mutator(seed_path.read_bytes(), rng)
    path = work / kind / m.expect.get("name", seed_path.name)
    path.parent.mkdir(parents=True, exist_ok=True)
    for old in path.parent.iterdir():
        old.unlink()
    path.write_bytes(m.data)
    try:  # the timer starts inside the try: an alarm always lands in the handlers below
        signal.setitimer(signal.ITIMER_REAL, ctx.get("timeout_s", CASE_TIMEOUT_S))
        TARGETS[kind](path, m.data, m.expect, {**ctx, "case": case})
    except DescentInputError as exc:
        if str(path) not in str(exc):
            return mutator.__name__, "failure", f"DescentInputError does not name the file: {exc}"
        if m.expect.get("field") and exc.field != m.expect["field"]:
            return mutator.__name__, "failure", f"DescentInputError names field {exc.field!r}, not {m.expect['field']!r}"
        return mutator.__name__, "error", None
    except Exception as exc:  # the fuzzer's purpose: any other exception is a finding
        tb = traceback.format_exc(limit=-3)
        return mutator.__name__, "failure", f"{type(exc).__name__}: {exc}\n{tb}"
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
    if m.expect.get("error") and not (kind == "yaml" and not m.data.strip()):  # empty YAML = all defaults
        return mutator.__name__, "failure", "accepted a file that must be refused"
    return mutator.__name__, "loaded", None


def fuzz(seeds: Mapping[str, Path], work_dir: Path, cases: int, seed: int = 0,
         kinds: Tuple[str, ...] = KINDS + ("icao",), case_timeout_s: float = CASE_TIMEOUT_S) -> FuzzReport:
    """Run ``cases`` cases, cycling through ``kinds``; returns the :class:`FuzzReport`.

    Args:
        seeds: ``{kind: valid seed file}`` from :func:`~descent_pyg.reliability.seeds.make_seed_files`.
        work_dir: scratch folder for mutated files.
        cases: number of cases.
        seed: master seed (case ``i`` is reproducible from ``(seed, i)``).
        case_timeout_s: a case still running after this many seconds is a failure (a hang).
    """
    work_dir = Path(work_dir)
    ctx = {"limits": read_limits(seeds["limits"]), "timeout_s": case_timeout_s}
    report = FuzzReport()
    previous = signal.signal(signal.SIGALRM, _alarm)
    logging.getLogger("descent_pyg").setLevel(logging.ERROR)  # drop warnings are expected by the thousand
    t0 = time.perf_counter()
    try:
        for case in range(cases):
            kind = kinds[case % len(kinds)]
            name, outcome, text = run_case(kind, seeds, work_dir, case, seed, ctx)
            report.outcomes[(kind, name, outcome)] += 1
            if outcome == "failure":
                report.failures.append({"case": case, "seed": seed, "kind": kind, "mutator": name, "error": text})
    finally:
        signal.signal(signal.SIGALRM, previous)
        logging.getLogger("descent_pyg").setLevel(logging.NOTSET)
    report.cases, report.seconds = cases, time.perf_counter() - t0
    log.info("fuzz: %d cases in %.1f s, %d failures", cases, report.seconds, len(report.failures))
    return report

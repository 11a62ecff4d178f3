"""Value-level mutators for every reader: numbers that parse but are absurd or odd.

Huge and tiny finite numbers, negative zero, values one step outside each plausible range
(:func:`~descent_pyg.core.limits.plausible_ranges` for the trajectory CSV; ±90/±180 degrees for the
map; the validation bounds of limits.json) and numbers in exotic spellings. Each mutator follows
:data:`~descent_pyg.reliability.mutators.Mutator`. The expectation is built from the planted text
alone: a spelling outside plain decimal notation (``0x1p3``, ``1_000``, non-ASCII digits) must be
refused, an equivalent spelling (``1.5e+01``, `` 15``, ``+15``) must return the value exactly.
"""

from __future__ import annotations

import io
import json
import math
import pickle
import xml.etree.ElementTree as ET
from typing import Callable, Dict, List, Optional, Tuple

import numpy as np
import torch
import yaml

from descent_pyg.core.limits import ALTITUDE_ENVELOPE_FT
from descent_pyg.data.amelia_csv import COLUMNS, RANGE_REASONS
from descent_pyg.reliability.formats import _torch_bytes
from descent_pyg.reliability.mutators import (NUMERIC_VALUE_COLUMNS, Mutation, Mutator, _csv_bytes, _csv_rows,
                                              _pick_rows, seed_ranges)

HUGE = ("1e308", "-1e308", "1.7976931348623157e308", "-1.7976931348623157e308", "1e30", "-1e30", "9.3e18")
TINY = ("5e-324", "-5e-324", "1e-300", "2.2250738585072014e-308", "-0.0", "-0")
NON_FINITE_WORDS = ("Infinity", "-Infinity", "NaN", "+inf")
INT_COLUMNS = ("Frame", "ID")
NUMBER_COLUMNS = tuple(c for c in COLUMNS if c != "Interp")
INT64_MAX = np.iinfo(np.int64).max
_DIGITS = "0123456789"
# Spellings that Python's float() may take but a CSV/JSON/XML number never has: refused.
REFUSED: Tuple[Callable[[str], str], ...] = (
    lambda t: float.hex(float(t)),
    lambda t: "0x1p3",
    lambda t: _underscore(t),
    lambda t: t.translate(str.maketrans(_DIGITS, "٠١٢٣٤٥٦٧٨٩")),  # Arabic-Indic digits
    lambda t: t.translate(str.maketrans(_DIGITS, "０１２３４５６７８９")),  # full-width digits
)
# Equivalent spellings of the same number: accepted, value unchanged.
ACCEPTED: Tuple[Callable[[str], str], ...] = (
    lambda t: f"{float(t):.17e}", lambda t: f"{float(t):.17E}", lambda t: " " + t, lambda t: t + "  ",
    lambda t: t if t.startswith("-") else "+" + t,
)


def _underscore(text: str) -> str:
    """Insert ``_`` between the first two adjacent digits (``1_000`` when there are none)."""
    for i in range(len(text) - 1):
        if text[i].isdigit() and text[i + 1].isdigit():
            return text[: i + 1] + "_" + text[i + 1:]
    return "1_000"


def _pick(rng: np.random.Generator, items: Tuple) -> object:
    return items[int(rng.integers(len(items)))]


def outside_text(lo: float, hi: float, integer: bool, rng: np.random.Generator) -> str:
    """A number one step (one ulp, or 1 for integers) below ``lo`` or above ``hi``."""
    below = rng.random() < 0.5
    if integer:
        return str(int(lo) - 1 if below else int(hi) + 1)
    return repr(float(np.nextafter(lo, -np.inf) if below else np.nextafter(hi, np.inf)))


def inside_texts(lo: float, hi: float) -> List[str]:
    """Edge values that lie inside ``[lo, hi]``: both ends, one ulp inwards, and the tiny numbers inside."""
    edges = [lo, hi, float(np.nextafter(lo, hi)), float(np.nextafter(hi, lo))]
    return [repr(float(v)) for v in edges] + [t for t in TINY if lo <= float(t) <= hi]


def csv_reason(col: str, text: str) -> Optional[str]:
    """Drop reason the reader must give for a plain-decimal ``text`` in ``col`` (``None``: kept)."""
    value = float(text)
    if col in INT_COLUMNS:
        if not math.isfinite(value) or abs(int(value)) > INT64_MAX:
            return "non_numeric"
        value = int(value)
    elif not math.isfinite(value):
        return "non_finite"
    if col not in RANGE_REASONS:
        return None
    lo, hi = seed_ranges()[col]
    return RANGE_REASONS[col] if not lo <= value <= hi else None


def _plant(data: bytes, rng: np.random.Generator, col: str, make: Callable[[str], str],
           refused: bool = False) -> Mutation:
    """Replace ``col`` in one to five rows by ``make(old text)``; expect the drops / values that follow.

    ``refused``: the new spellings are foreign (``non_numeric`` whatever Python's float makes of them).
    """
    header, rows = _csv_rows(data)
    j = COLUMNS.index(col)
    drops: Dict[str, int] = {}
    values = []
    for r in _pick_rows(rng, len(rows)):
        new = make(rows[r][j])
        reason = "non_numeric" if refused else csv_reason(col, new)
        if reason is None and col in NUMERIC_VALUE_COLUMNS:
            values.append((int(rows[r][1]), int(rows[r][0]), col, float(new)))
        rows[r][j] = new
        if reason is not None:
            drops[reason] = drops.get(reason, 0) + 1
    return Mutation(_csv_bytes(header, rows), {"drops": drops, "values": values})


def csv_value_edges(data: bytes, rng: np.random.Generator) -> Mutation:
    """Values just outside a column's plausible range, huge or tiny finite numbers, or exact edges."""
    col = str(_pick(rng, tuple(RANGE_REASONS)))
    lo, hi = seed_ranges()[col]
    integer = col in INT_COLUMNS
    kind = int(rng.integers(2 if integer else 4))  # kept values of Frame/ID would change the row's key
    if kind == 0:
        return _plant(data, rng, col, lambda t: outside_text(lo, hi, integer, rng))
    if kind == 1:
        return _plant(data, rng, col, lambda t: str(_pick(rng, HUGE)))
    if kind == 2:
        return _plant(data, rng, col, lambda t: str(_pick(rng, TINY)))
    return _plant(data, rng, col, lambda t: str(_pick(rng, tuple(inside_texts(lo, hi)))))


def csv_number_spellings(data: bytes, rng: np.random.Generator) -> Mutation:
    """A column's numbers respelled: equivalent forms are kept, foreign forms and inf/nan words dropped."""
    col = str(_pick(rng, NUMBER_COLUMNS))
    kind = int(rng.integers(3))
    if kind == 0:
        return _plant(data, rng, col, lambda t: _pick(rng, ACCEPTED)(t))
    if kind == 1:
        return _plant(data, rng, col, lambda t: str(_pick(rng, NON_FINITE_WORDS)))
    return _plant(data, rng, col, lambda t: _pick(rng, REFUSED)(t), refused=True)


CSV_VALUE_MUTATORS: Tuple[Mutator, ...] = (csv_value_edges, csv_number_spellings)


# ------------------------------------------------------------------------------- other readers
def edge_number(lo: float, hi: float, rng: np.random.Generator) -> Tuple[float, bool]:
    """``(value, must_refuse)`` for a reader accepting ``[lo, hi]``: one ulp outside, huge/non-finite, or an
    inside edge (both ends, one ulp inwards, tiny numbers, negative zero)."""
    kind = int(rng.integers(3))
    if kind == 0:
        value = float(outside_text(lo, hi, False, rng))
    elif kind == 1:
        value = float(str(_pick(rng, HUGE + ("Infinity", "NaN"))))
    else:
        value = float(str(_pick(rng, tuple(inside_texts(lo, hi)))))
    return value, not (math.isfinite(value) and lo <= value <= hi)


def number_text(lo: float, hi: float, rng: np.random.Generator) -> Tuple[str, bool]:
    """``(text, must_refuse)``: :func:`edge_number` as text, half the time in an accepted or foreign spelling."""
    value, refuse = edge_number(lo, hi, rng)
    text = repr(value) if math.isfinite(value) else str(_pick(rng, ("Infinity", "-Infinity", "NaN")))
    if rng.random() < 0.5 or not math.isfinite(value):
        return text, refuse
    if rng.random() < 0.5:
        return _pick(rng, REFUSED)(text), True
    return _pick(rng, ACCEPTED)(text), refuse


def osm_values(data: bytes, rng: np.random.Generator) -> Mutation:
    """One node's lat or lon set to an edge, absurd or oddly spelled number."""
    root = ET.fromstring(data)
    node = root.findall("node")[int(rng.integers(len(root.findall("node"))))]
    attr = str(_pick(rng, ("lat", "lon")))
    bound = 90.0 if attr == "lat" else 180.0
    text, refuse = number_text(-bound, bound, rng)
    node.set(attr, text)
    expect = {"error": True} if refuse else {"values": [(attr, int(node.get("id")), float(text))]}
    return Mutation(ET.tostring(root), expect)


def limits_numbers(data: bytes, rng: np.random.Generator) -> Mutation:
    """ref_lat / ref_lon / limits.Altitude bound written as an edge, absurd or oddly spelled JSON number."""
    obj = json.loads(data)
    key = str(_pick(rng, ("ref_lat", "ref_lon", "min", "max")))
    alt = obj["limits"]["Altitude"]
    if key == "min":  # accepted: envelope floor <= min < max
        lo, hi = ALTITUDE_ENVELOPE_FT[0], float(np.nextafter(alt["max"], -np.inf))
    elif key == "max":  # accepted: min < max <= envelope ceiling
        lo, hi = float(np.nextafter(alt["min"], np.inf)), ALTITUDE_ENVELOPE_FT[1]
    else:
        lo, hi = (-90.0, 90.0) if key == "ref_lat" else (-180.0, 180.0)
    text, refuse = number_text(lo, hi, rng)
    (alt if key in ("min", "max") else obj)[key] = "@@"
    out = json.dumps(obj).replace('"@@"', text).encode()
    refuse = refuse or text.startswith("+")  # JSON has no leading plus
    if refuse:
        return Mutation(out, {"error": True})
    return Mutation(out, {"values": [(key, float(text))]} if key.startswith("ref") else {})


def pkl_numbers(data: bytes, rng: np.random.Generator) -> Mutation:
    """One graph node's x (lon) or y (lat) set to an edge or absurd float; out of range must be refused."""
    obj = pickle.loads(data)
    graph = obj["graph_networkx"]
    node = list(graph.nodes)[int(rng.integers(graph.number_of_nodes()))]
    key = str(_pick(rng, ("x", "y")))
    bound = 180.0 if key == "x" else 90.0
    value, refuse = edge_number(-bound, bound, rng)
    graph.nodes[node][key] = value
    return Mutation(pickle.dumps(obj), {"error": True} if refuse else {})


YAML_NUMBERS = ("1.0e-3", "1e-3", ".inf", "-.inf", ".nan", "-0.0", "1.0e+308", "5e-324", "1_000.0", "0x1p3",
                "0x10", "1.5E+00", " 0.01", "+0.01", "-1.0", "1e400")


def yaml_numbers(data: bytes, rng: np.random.Generator) -> Mutation:
    """train.lr written in a YAML number spelling: a YAML float/int in (0, 10] comes back exactly; a string, NaN,
    an infinity or an out-of-range number is refused (core.config checks the optimiser settings' ranges)."""
    obj = yaml.safe_load(data)
    text = str(_pick(rng, YAML_NUMBERS))
    obj["train"]["lr"] = "@@"
    parsed = yaml.safe_load(f"v: {text}")["v"]
    if isinstance(parsed, bool) or not isinstance(parsed, (int, float)):
        expect: Dict = {"error": True}
    elif not (math.isfinite(parsed) and 0.0 < parsed <= 10.0):
        expect = {"error": True}
    else:
        expect = {"values": [("train.lr", float(parsed))]}
    return Mutation(yaml.safe_dump(obj).replace("'@@'", text).encode(), expect)


def ckpt_numbers(data: bytes, rng: np.random.Generator) -> Mutation:
    """Absurd numbers inside a checkpoint: epoch, config lr, or a whole weight tensor (loads or refuses)."""
    state = torch.load(io.BytesIO(data), weights_only=True)
    value, _ = edge_number(-1.0, 1.0, rng)
    kind = int(rng.integers(3))
    if kind == 0:
        state["epoch"] = _pick(rng, (-1, 2 ** 70, value))
    elif kind == 1:
        state["config"]["train"]["lr"] = value
    else:
        name = sorted(state["model"])[int(rng.integers(len(state["model"])))]
        weight = state["model"][name]
        if weight.is_floating_point():  # float32 weights: 1e308 becomes inf (a cast, not an error)
            state["model"][name] = torch.full(weight.shape, value, dtype=torch.float64).to(weight.dtype)
    return Mutation(_torch_bytes(state))


VALUE_MUTATORS: Dict[str, Tuple[Mutator, ...]] = {
    "csv": CSV_VALUE_MUTATORS, "osm": (osm_values,), "limits": (limits_numbers,), "pkl": (pkl_numbers,),
    "yaml": (yaml_numbers,), "checkpoint": (ckpt_numbers,),
}

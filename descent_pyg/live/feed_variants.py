"""Feed variants of a recorded hour: the ways receivers and services deliver ADS-B, built from one Amelia CSV.

The reference is the *1 Hz baseline*: every ``[ORG]`` row of the CSV's first seconds as a ``traffic`` JSON line at
its integer second (icao24 from the track ID, callsign ``T<ID>``). Each variant changes one thing
(:data:`VARIANTS`): arrival jitter, report rate, irregular report times, the readsb or OpenSky convention, µs
timestamps, one timestamp an hour ahead, one 500 m position jump, two aircraft sharing an icao24, a 20 s gap.
Positions between the recorded seconds are interpolated linearly along the recorded track.

:func:`score_predictions` compares a ``descent live`` prediction file with the recorded track: agent-ticks
predicted (by callsign and second), minFDE at 10 s, and the records of named agents, so that a variant can be
set against the baseline.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Dict, Iterable, List, Mapping, Optional, Tuple

import numpy as np

from descent_pyg.data.amelia_csv import COLUMNS, INTERP_ORG, parse_track_name

FT_PER_M = 1.0 / 0.3048
KT_PER_MPS = 3600.0 / 1852.0
JUMP_M = 500.0
GAP_S = 20
HORIZON_S = 10

Record = Dict[str, float]
Truth = Dict[int, Dict[str, np.ndarray]]


def read_truth(path: Path, seconds: int) -> Truth:
    """Per track ID, the CSV's first ``seconds`` frames: ``t`` (unix s), ``lat``, ``lon``, ``alt`` ft, ``speed``
    kt, ``track`` deg, ``type``, ``xy`` ``[T, 2]`` m (north, east) and ``org`` (``[ORG]`` rows)."""
    base = parse_track_name(path)[1]
    rows: Dict[int, List[List[float]]] = {}
    with open(path, newline="") as fh:
        reader = csv.reader(fh)
        assert [c.strip() for c in next(reader)] == list(COLUMNS)
        for cells in reader:
            r = dict(zip(COLUMNS, cells))
            if int(r["Frame"]) >= seconds:
                continue
            rows.setdefault(int(r["ID"]), []).append(
                [base + int(r["Frame"]), float(r["Lat"]), float(r["Lon"]), float(r["Altitude"]), float(r["Speed"]),
                 float(r["Heading"]), float(r["Type"]), float(r["x"]) * 1000.0, float(r["y"]) * 1000.0,
                 float(r["Interp"] == INTERP_ORG)])
    out: Truth = {}
    for ident, vals in rows.items():
        a = np.array(sorted(vals))
        out[ident] = {"t": a[:, 0], "lat": a[:, 1], "lon": a[:, 2], "alt": a[:, 3], "speed": a[:, 4], "track": a[:, 5],
                      "type": a[:, 6], "xy": a[:, 7:9], "org": a[:, 9] > 0}
    return out


def callsign(ident: int) -> str:
    return f"T{ident}"


def icao24(ident: int) -> str:
    return format(ident & 0xFFFFFF, "06x")


def sample(truth: Truth, ident: int, t: float) -> Record:
    """The recorded track of ``ident`` at time ``t`` (linear between its seconds; heading and speed of the earlier)."""
    tr = truth[ident]
    k = int(np.clip(np.searchsorted(tr["t"], t, side="right") - 1, 0, len(tr["t"]) - 1))
    return {"t": float(t), "id": ident, "lat": float(np.interp(t, tr["t"], tr["lat"])),
            "lon": float(np.interp(t, tr["t"], tr["lon"])), "alt": float(tr["alt"][k]), "speed": float(tr["speed"][k]),
            "track": float(tr["track"][k]), "type": float(tr["type"][k])}


def baseline_records(truth: Truth) -> List[Record]:
    """Every ``[ORG]`` row as a report at its second, in time then ID order."""
    recs = [sample(truth, i, float(t)) for i, tr in truth.items() for t in tr["t"][tr["org"]]]
    return sorted(recs, key=lambda r: (r["t"], r["id"]))


def traffic_line(r: Record, scale: float = 1.0, code: Optional[str] = None) -> str:
    t = r["t"] * scale
    return json.dumps({"timestamp": int(round(t)) if scale > 1 else t, "icao24": code or icao24(int(r["id"])),
                       "callsign": callsign(int(r["id"])), "latitude": r["lat"], "longitude": r["lon"],
                       "altitude": r["alt"], "groundspeed": r["speed"], "track": r["track"], "onground": r["alt"] <= 0.0,
                       "category": "C2" if r["type"] == 1 else "A3"})


def readsb_line(r: Record) -> str:
    seen = 0.3
    return json.dumps({"now": r["t"] + seen, "hex": icao24(int(r["id"])), "flight": f"{callsign(int(r['id'])):<8}",
                       "alt_baro": "ground" if r["alt"] <= 0.0 else round(r["alt"]), "gs": r["speed"], "track": r["track"],
                       "lat": r["lat"], "lon": r["lon"], "seen_pos": seen, "category": "C2" if r["type"] == 1 else "A3"})


def opensky_line(r: Record) -> str:
    ground = r["alt"] <= 0.0
    return json.dumps({"icao24": icao24(int(r["id"])), "callsign": f"{callsign(int(r['id'])):<8}",
                       "time_position": int(r["t"]), "last_contact": int(r["t"]), "longitude": r["lon"],
                       "latitude": r["lat"], "baro_altitude": None if ground else r["alt"] / FT_PER_M,
                       "on_ground": ground, "velocity": r["speed"] / KT_PER_MPS, "true_track": r["track"],
                       "category": 18 if r["type"] == 1 else 4})


def _by_agent(recs: Iterable[Record]) -> Dict[int, List[Record]]:
    out: Dict[int, List[Record]] = {}
    for r in recs:
        out.setdefault(int(r["id"]), []).append(r)
    return out


def _ordered(recs: List[Record]) -> List[Record]:
    return sorted(recs, key=lambda r: (r["t"], r["id"]))


def _every(truth: Truth, period: float) -> List[Record]:
    """Each agent reported every ``period`` s from its first recorded second (a receiver reports an aircraft when
    it first hears it)."""
    out = []
    for i, tr in truth.items():
        out += [sample(truth, i, t) for t in np.arange(tr["t"][0], tr["t"][-1] + 1e-9, period)]
    return _ordered(out)


def _irregular(truth: Truth, rng: np.random.Generator) -> List[Record]:
    out = []
    for i, tr in truth.items():
        t = float(tr["t"][0])
        while t <= tr["t"][-1]:
            out.append(sample(truth, i, round(t, 3)))
            t += float(rng.uniform(0.5, 3.0))
    return _ordered(out)


def _jitter(recs: List[Record], rng: np.random.Generator) -> List[Record]:
    """Arrival order shuffled by ±0.5 s; each agent's own reports stay in order (as receivers deliver them)."""
    keyed = []
    for rs in _by_agent(recs).values():
        keys = np.sort(np.array([r["t"] for r in rs]) + rng.uniform(-0.5, 0.5, len(rs)))
        keyed += list(zip(keys, [r["id"] for r in rs], rs))
    return [r for _, _, r in sorted(keyed, key=lambda k: (k[0], k[1]))]


def moving_agent(recs: List[Record], min_speed_kt: float = 10.0) -> Tuple[int, int]:
    """``(ID, index into recs)``: a report in the middle of the feed of an agent moving faster than ``min_speed_kt``."""
    for k in range(len(recs) // 2, len(recs)):
        if recs[k]["speed"] >= min_speed_kt:
            return int(recs[k]["id"]), k
    raise ValueError("no moving agent in the second half of the feed")


def _shifted(truth: Truth, r: Record, metres: float) -> Record:
    """``r`` moved ``metres`` towards the airport reference point (so it stays inside the fence)."""
    tr = truth[int(r["id"])]
    xy = tr["xy"][int(np.searchsorted(tr["t"], r["t"]))]
    d = -xy / max(float(np.linalg.norm(xy)), 1.0) * metres  # north, east m
    return {**r, "lat": r["lat"] + d[0] / 111_320.0, "lon": r["lon"] + d[1] / (111_320.0 * np.cos(np.radians(r["lat"])))}


def _shared(recs: List[Record]) -> Tuple[List[str], Tuple[int, int]]:
    """Two agents reported throughout most of the feed share the first one's icao24."""
    spans = {i: (rs[0]["t"], rs[-1]["t"]) for i, rs in _by_agent(recs).items()}
    a, b = sorted(spans, key=lambda i: spans[i][0] - spans[i][1])[:2]
    return [traffic_line(r, code=icao24(a) if r["id"] == b else None) for r in recs], (a, b)


def _gap(recs: List[Record]) -> Tuple[List[Record], int]:
    ident, k = moving_agent(recs)
    t0 = recs[k]["t"]
    return [r for r in recs if not (r["id"] == ident and t0 <= r["t"] < t0 + GAP_S)], ident


def _twice(truth: Truth, recs: List[Record]) -> List[Record]:
    """2 Hz: each report and one half a second later (within the recorded track)."""
    half = [sample(truth, int(r["id"]), r["t"] + 0.5) for r in recs if r["t"] + 0.5 <= truth[int(r["id"])]["t"][-1]]
    return _ordered(recs + half)


def variant_lines(truth: Truth, seed: int = 0) -> Dict[str, Tuple[List[str], Dict[str, object]]]:
    """Every variant's lines and what was changed (``{"agents": [...], ...}``), the baseline first."""
    rng = np.random.default_rng(seed)
    base = baseline_records(truth)
    plain = [traffic_line(r) for r in base]
    ahead_id, ahead_k = moving_agent(base)
    ahead = list(plain)
    ahead[ahead_k] = traffic_line({**base[ahead_k], "t": base[ahead_k]["t"] + 3600.0})
    jump_id, jump_k = moving_agent(base, 20.0)
    jump = list(plain)
    jump[jump_k] = traffic_line(_shifted(truth, base[jump_k], JUMP_M))
    shared, pair = _shared(base)
    gap, gap_id = _gap(base)
    out: Dict[str, Tuple[List[str], Dict[str, object]]] = {
        "baseline_1hz": (plain, {}),
        "jitter_0.5s": ([traffic_line(r) for r in _jitter(base, rng)], {}),
        "rate_2hz": ([traffic_line(r) for r in _twice(truth, base)], {}),
        "irregular_0.5-3s": ([traffic_line(r) for r in _irregular(truth, rng)], {}),
        "rate_5s": ([traffic_line(r) for r in _every(truth, 5.0)], {}),
        "rate_10s": ([traffic_line(r) for r in _every(truth, 10.0)], {}),
        "readsb": ([readsb_line(r) for r in base], {}),
        "opensky": ([opensky_line(r) for r in base], {}),
        "hour_ahead": (ahead, {"agents": [ahead_id], "line": ahead_k + 1, "end": int(base[-1]["t"])}),
        "microseconds": ([traffic_line(r, scale=1e6) for r in base], {}),
        "jump_500m": (jump, {"agents": [jump_id], "line": jump_k + 1}),
        "shared_icao24": (shared, {"agents": list(pair)}),
        "gap_20s": ([traffic_line(r) for r in gap], {"agents": [gap_id]}),
    }
    for name, (lines, info) in out.items():
        info.setdefault("end", int(max(_line_time(x) for x in lines)))
    return out


def _line_time(line: str) -> float:
    """A variant line's report time (any of the conventions written here)."""
    obj = json.loads(line)
    if "now" in obj:
        return obj["now"] - obj["seen_pos"]
    t = obj.get("timestamp", obj.get("time_position"))
    return t / 1e6 if t > 1e14 else t


def write_variants(truth: Truth, folder: Path, seed: int = 0,
                   names: Optional[Iterable[str]] = None) -> Dict[str, Tuple[Path, Dict[str, object]]]:
    """Write the variants (all, or ``names``) as ``<name>.jsonl`` under ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    out = {}
    for name, (lines, info) in variant_lines(truth, seed).items():
        if names is None or name in names:
            path = folder / f"{name}.jsonl"
            path.write_text("\n".join(lines) + "\n")
            out[name] = (path, info)
    return out


def truth_id(rec: Mapping[str, object]) -> Optional[int]:
    """The track ID of a prediction record (from its ``T<ID>`` callsign)."""
    cs = str(rec.get("callsign") or "")
    return int(cs[1:]) if cs.startswith("T") and cs[1:].isdigit() else None


def score_predictions(path: Path, truth: Truth, horizon: int = HORIZON_S) -> Dict[Tuple[int, int], float]:
    """``{(ID, t): minFDE at horizon (m), NaN without a recorded position then}`` of a prediction file's records of
    recorded agents at their recorded seconds (an agent predicted after its track ended is not counted)."""
    out: Dict[Tuple[int, int], float] = {}
    for line in Path(path).read_text().splitlines():
        rec = json.loads(line)
        ident = truth_id(rec)
        t = int(rec["t"])
        if ident is None or ident not in truth or not truth[ident]["t"][0] <= t <= truth[ident]["t"][-1]:
            continue
        ends = np.array([[m["x_m"][horizon - 1], m["y_m"][horizon - 1]] for m in rec["modes"]])
        out[(ident, t)] = track_fde(truth, ident, t, ends, horizon)
    return out


def track_fde(truth: Truth, ident: int, t: int, ends: np.ndarray, horizon: int = HORIZON_S) -> float:
    """minFDE (m) of mode end points ``ends [k, 2]`` at ``t + horizon`` (NaN when the track has no row then)."""
    tr = truth[ident]
    k = int(np.searchsorted(tr["t"], t + horizon))
    if k < len(tr["t"]) and tr["t"][k] == t + horizon:
        return float(np.min(np.linalg.norm(ends - tr["xy"][k], axis=1)))
    return float("nan")


def compare(variant: Mapping[Tuple[int, int], float], baseline: Mapping[Tuple[int, int], float],
            end: Optional[int] = None) -> Dict[str, float]:
    """Agent-ticks of the baseline the variant predicted (share) and minFDE at the horizon over the agent-ticks both
    predicted (variant, baseline, ratio); only seconds up to ``end``, the variant's last report (a sparse feed's
    file ends up to one report interval before the baseline's)."""
    if end is not None:
        baseline = {k: v for k, v in baseline.items() if k[1] <= end}
    both = [k for k in baseline if k in variant and np.isfinite(baseline[k]) and np.isfinite(variant[k])]
    v = float(np.mean([variant[k] for k in both])) if both else float("nan")
    b = float(np.mean([baseline[k] for k in both])) if both else float("nan")
    share = sum(1 for k in baseline if k in variant) / max(1, len(baseline))
    return {"agent_ticks": len(variant), "baseline_agent_ticks": len(baseline), "share": share, "min_fde": v,
            "baseline_min_fde": b, "fde_ratio": v / b if b > 0 else float("nan")}


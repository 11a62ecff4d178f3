"""Separation events and false separation warnings by manoeuvre: what the two agents were doing at the second.

A pair at a second is one of:

- *behind* / *passing* a *parked* or *stopped* agent: one of the two stands (slower than ``STANDING_MPS``); it is
  *parked* when it has stood for the whole ``PARKED_S`` before (at a stand, or held), else *stopped* (a queue); the
  mover is *behind* it when it heads at it (the angle between its velocity and the line to the standing agent within
  ``HEADING_AT_DEG``), else *passing* it;
- *both moving*: *same way*, *head-on* or *crossing* by the angle between their velocities (within ``SAME_WAY_DEG``
  of each other, of opposite ways, or between).

:func:`by_manoeuvre` reads a replay's ``alerts_eval.json`` records (events with each predictor's warning time,
alert episodes with whether they matched) and the root's tracks, and counts per manoeuvre the separation events,
those each predictor warned at least ``lead_s`` ahead, and each predictor's false separation warnings.
"""

from __future__ import annotations

from pathlib import Path
from typing import Dict, List, Mapping, Sequence, Tuple

import numpy as np

from descent_pyg.data.amelia_csv import airport_limits, list_track_files, read_track_file
from descent_pyg.live.alerts import SEPARATION, WARNING
from descent_pyg.live.events import track_positions
from descent_pyg.maps.runway_zones import STANDING_MPS

PARKED_S = 60
HEADING_AT_DEG = 25.0
SAME_WAY_DEG = 45.0
MANOEUVRES = ("behind a parked agent", "passing a parked agent", "behind a stopped agent", "passing a stopped agent",
              "both moving, same way", "both moving, head-on", "both moving, crossing")


def _unit(v: np.ndarray) -> np.ndarray:
    return v / max(float(np.linalg.norm(v)), 1e-9)


def pair_manoeuvre(xy: np.ndarray, speed: np.ndarray, i: int, j: int, s: int) -> str:
    """The manoeuvre of agents ``i`` and ``j`` at column ``s``. Shapes: xy ``[N, T, 2]`` m, speed ``[N, T]`` m/s
    (one column per second)."""
    before, now = (s - 1, s) if s > 0 else (0, 1)
    vel = {k: xy[k, now] - xy[k, before] for k in (i, j)}
    if min(speed[i, s], speed[j, s]) < STANDING_MPS:
        still, mover = (i, j) if speed[i, s] <= speed[j, s] else (j, i)
        parked = s >= PARKED_S and bool(np.nanmax(speed[still, s - PARKED_S:s + 1]) < STANDING_MPS)
        at = float(_unit(xy[still, s] - xy[mover, s]) @ _unit(vel[mover]))
        where = "behind" if at >= np.cos(np.radians(HEADING_AT_DEG)) else "passing"
        return f"{where} a {'parked' if parked else 'stopped'} agent"
    c = float(_unit(vel[i]) @ _unit(vel[j]))
    if c >= np.cos(np.radians(SAME_WAY_DEG)):
        return "both moving, same way"
    return "both moving, head-on" if c <= -np.cos(np.radians(SAME_WAY_DEG)) else "both moving, crossing"


def by_manoeuvre(report: Mapping, root: Path, predictors: Sequence[str], lead_s: int = 10) -> Dict[str, Dict]:
    """``{manoeuvre: {events, warned: {predictor: n}, false_warnings: {predictor: n}}}`` of one replay report
    (``alerts_eval.json``, warning stage) over the recorded files of ``root``."""
    icao = str(report["info"]["airport"])
    paths = {p.name: p for p in list_track_files(root, icao)}
    limits = airport_limits(root, icao)
    cache: Dict[str, Tuple] = {}

    def where(file: str, agents: Sequence[int], t: int) -> str:
        if file not in cache:
            tf = read_track_file(paths[file], limits)
            xy, speed = track_positions(tf)
            col = np.full(int(tf.frames.max()) + 1, -1, dtype=np.int64)
            col[tf.frames.astype(np.int64)] = np.arange(len(tf.frames))
            cache[file] = (tf, xy, speed, {int(a): k for k, a in enumerate(tf.agent_ids)}, col)
        tf, xy, speed, row, col = cache[file]
        return pair_manoeuvre(xy, speed, row[int(agents[0])], row[int(agents[1])], int(col[int(t - tf.unix_start)]))

    out = {m: {"events": 0, "warned": {p: 0 for p in predictors}, "false_warnings": {p: 0 for p in predictors}}
           for m in MANOEUVRES}
    for e in report["events"]:
        if e["kind"] == SEPARATION and e["warnable"]:
            row = out[where(e["file"], e["agents"], e["t"])]
            row["events"] += 1
            for p in predictors:
                row["warned"][p] += int((e["warning_s"][WARNING][p] or -1) >= lead_s)
    for a in report["alerts"]:
        if a["kind"] == SEPARATION and a["predictor"] in predictors and a["first_warning_t"] is not None \
                and not a["matched"][WARNING]:
            out[where(a["file"], a["agents"], a["first_warning_t"])]["false_warnings"][a["predictor"]] += 1
    return out


def markdown(table: Mapping[str, Mapping], predictors: Sequence[str], lead_s: int = 10) -> str:
    head = " | ".join(f"{p} warned ≥ {lead_s} s | {p} false warnings" for p in predictors)
    lines = [f"| manoeuvre | events | {head} |", "|---|---|" + "---|---|" * len(predictors)]
    for m, row in table.items():
        cells: List[str] = []
        for p in predictors:
            n = row["warned"][p]
            cells += [f"{n} ({n / row['events']:.2f})" if row["events"] else "–", str(row["false_warnings"][p])]
        lines.append(f"| {m} | {row['events']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"

"""Tiny hand-made Amelia CSVs shared by the data tests (helpers only, no tests)."""

from __future__ import annotations

from pathlib import Path
from typing import Iterable, Sequence, Tuple

HEADER = "Frame,ID,Altitude,Speed,Heading,Lat,Lon,Range,Bearing,Type,Interp,x,y"
Row = Tuple[int, int, float, int, str, float, float]  # frame, id, speed, type, interp, x_km, y_km


def row_text(frame: int, agent: int, speed: float, typ: int, interp: str, x: float, y: float) -> str:
    return f"{frame},{agent},100.0,{speed},90.0,42.36,-71.0,1.0,0.5,{float(typ)},{interp},{x},{y}"


def write_csv(path: Path, rows: Iterable[Row], header: str = HEADER) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(header + "\n" + "".join(row_text(*r) + "\n" for r in rows))
    return path


def track(agent: int, frames: Sequence[int], speed: float = 10.0, typ: int = 0, org: Sequence[bool] = (),
          y: float = 0.0) -> list:
    """Rows of one agent moving 20 m per frame along x (org defaults to all [ORG])."""
    flags = list(org) if org else [True] * len(frames)
    return [(f, agent, speed, typ, "[ORG]" if o else "[INT]", 0.02 * f, y) for f, o in zip(frames, flags)]

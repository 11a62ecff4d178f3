"""JSON-lines outputs of ``descent live``: one prediction line per agent per tick, one line per alert change.

Prediction line::

    {"t": 1672574400, "time": "2023-01-01T12:00:00Z", "airport": "KMDW", "agent": 10595523, "icao24": "a1abc3",
     "callsign": "SWA1234", "type": "aircraft", "lat": 41.78, "lon": -87.75, "x_m": -120.4, "y_m": 310.2,
     "alt_ft": 0.0, "age_s": 0.0, "stale": false,
     "modes": [{"p": 0.61, "lat": [... F], "lon": [... F], "x_m": [... F], "y_m": [... F]}, ...]}

``x_m`` / ``y_m`` are metres north / east of the airport reference point (Amelia's frame); mode
positions are at seconds ``t+1 .. t+F``, modes sorted by probability. ``icao24`` / ``callsign`` are empty
for Amelia CSV rows; ``age_s`` is the time since the agent's newest report, ``stale`` true beyond the stale
limit (such agents take no part in the alerts).
"""

from __future__ import annotations

import datetime as dt
import json
import logging
import math
import sys
from pathlib import Path
from typing import IO, Any, Callable, Iterator, Mapping, Optional, Tuple

import numpy as np

from descent_pyg.core.geodesy import AirportFrame
from descent_pyg.live.predict import TickPrediction

log = logging.getLogger(__name__)

TYPE_NAMES = {0: "aircraft", 1: "vehicle", 2: "unknown"}
LATLON_DECIMALS = 7
XY_DECIMALS = 1


def finite(value: Any) -> Any:
    """``value`` with every non-finite float replaced by ``None`` (dicts and lists recursively)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {k: finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite(v) for v in value]
    return value


def iso_time(t: float) -> str:
    """UTC ISO-8601 of unix seconds (``Z`` suffix)."""
    return dt.datetime.fromtimestamp(float(t), tz=dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")


def prediction_records(pred: TickPrediction, frame: AirportFrame, icao: str,
                       labels: Optional[Callable[[int], Tuple[str, str]]] = None) -> Iterator[dict]:
    """One JSON-ready dict per agent of ``pred`` (format in the module docstring); ``labels``: agent id ->
    ``(icao24, callsign)``."""
    if pred.num_agents == 0:
        return
    lat, lon = frame.metric_to_latlon(pred.modes)  # [B, k, F] each
    lat0, lon0 = frame.metric_to_latlon(pred.pos)
    for i in range(pred.num_agents):
        order = np.argsort(-pred.probs[i], kind="stable")
        modes = [{"p": round(float(pred.probs[i, m]), 4),
                  "lat": np.round(lat[i, m], LATLON_DECIMALS).tolist(), "lon": np.round(lon[i, m], LATLON_DECIMALS).tolist(),
                  "x_m": np.round(pred.modes[i, m, :, 0], XY_DECIMALS).tolist(),
                  "y_m": np.round(pred.modes[i, m, :, 1], XY_DECIMALS).tolist()} for m in order]
        agent = int(pred.agent_ids[i])
        code, callsign = labels(agent) if labels is not None else ("", "")
        yield {"t": int(pred.t), "time": iso_time(pred.t), "airport": icao, "agent": agent, "icao24": code,
               "callsign": callsign, "type": TYPE_NAMES.get(int(pred.type_codes[i]), "unknown"),
               "lat": round(float(lat0[i]), LATLON_DECIMALS), "lon": round(float(lon0[i]), LATLON_DECIMALS),
               "x_m": round(float(pred.pos[i, 0]), XY_DECIMALS), "y_m": round(float(pred.pos[i, 1]), XY_DECIMALS),
               "alt_ft": round(float(pred.alt_ft[i]), 1), "age_s": round(float(pred.age_s[i]), 1),
               "stale": bool(pred.stale[i]), "modes": modes}


class JsonLinesWriter:
    """Appends JSON lines to a file (``"-"``: stdout), flushed once per tick.

    Args:
        path: the output file, ``"-"`` for stdout, or ``None`` for no output.
    """

    def __init__(self, path: Optional[str]) -> None:
        self.count = 0
        self._fh: Optional[IO[str]] = None
        self._own = False
        if path == "-":
            self._fh = sys.stdout
        elif path is not None:
            Path(path).parent.mkdir(parents=True, exist_ok=True)
            self._fh, self._own = open(path, "w", encoding="utf-8"), True

    def write(self, record: Mapping) -> None:
        """One JSON line; a NaN or infinity (not JSON) is written as ``null`` and logged."""
        if self._fh is not None:
            try:
                text = json.dumps(record, separators=(",", ":"), allow_nan=False)
            except ValueError:
                log.warning("output: a non-finite number in a record written as null: %s", sorted(record))
                text = json.dumps(finite(record), separators=(",", ":"), allow_nan=False)
            self._fh.write(text + "\n")
        self.count += 1

    def flush(self) -> None:
        if self._fh is not None:
            self._fh.flush()

    def close(self) -> None:
        if self._fh is None:
            return
        self._fh.flush()
        if self._own:
            self._fh.close()
        self._fh = None

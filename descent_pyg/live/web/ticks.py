"""One tick as the page draws it: a self-contained snapshot, so a client may skip to the newest at any time.

Snapshot::

    {"t": 1672574400, "time": "2023-01-01T12:00:00Z", "seq": 17,
     "agents": [{"id": 100023, "type": "aircraft", "callsign": "UAL12" (when the feed carries one),
                 "x": -120.4, "y": 310.2, "heading": 93.0, "speed_kt": 14.2,
                 "track": [[x, y], ...] (oldest first, the newest :data:`TRAIL_TICKS` ticks),
                 "modes": [{"p": 0.61, "xy": [[x, y], ... F]}, ...] (empty when not predicted this tick)}],
     "alerts": [{"id": 3, "kind": "runway_incursion", "stage": "warning" (when the alert carries one),
                 "agents": [a, b], "runway": "04R/22L", "probability": 0.93, "lead_s": 5, "t_conflict": ...,
                 "x": ..., "y": ..., "state": "open" | "closed", "closed_t": null | t}]}

Positions are metres north (``x``) / east (``y``) of the airport reference point. Every agent of the
tick's window is listed (also those without enough history to be predicted); its modes come from the
same prediction records ``--out`` writes, so whatever fields the feed adds to them reach the page as data.
"""

from __future__ import annotations

from collections import deque
from typing import Deque, Dict, List, Mapping, Optional, Sequence

import numpy as np

from descent_pyg.core import keys as K
from descent_pyg.live.output import TYPE_NAMES, XY_DECIMALS, iso_time
from descent_pyg.live.tracks import Window

TRAIL_TICKS = 30
CLOSED_KEEP_S = 10  # a closed alert stays in the snapshots this long (feed seconds), fading out on the page
TEXT_FIELDS = ("callsign",)  # optional text of a prediction record passed to the page (drawn as text only)
ALERT_FIELDS = ("id", "kind", "stage", "agents", "runway", "probability", "t_conflict")


def _r(v: float) -> float:
    return round(float(v), XY_DECIMALS)


def _modes(rec: Mapping) -> List[dict]:
    return [{"p": float(m["p"]), "xy": [[_r(x), _r(y)] for x, y in zip(m["x_m"], m["y_m"])]} for m in rec.get("modes", ())]


class TickSnapshots:
    """Builds the snapshots of successive ticks (keeps each agent's trail and each alert's last state)."""

    def __init__(self, trail_ticks: int = TRAIL_TICKS, closed_keep_s: int = CLOSED_KEEP_S) -> None:
        self.trail_ticks, self.closed_keep_s = trail_ticks, closed_keep_s
        self.trails: Dict[int, Deque[List[float]]] = {}
        self.alerts: Dict[int, dict] = {}
        self.seq = 0

    def _agents(self, win: Window, records: Sequence[Mapping]) -> List[dict]:
        by_id = {int(r["agent"]): r for r in records}
        last = win.seq[:, -1] if win.num_agents else np.zeros((0, len(K.SEQ_FIELDS)))  # [N, 9]
        out, alive = [], set()
        for i, agent in enumerate(win.agent_ids.tolist()):
            x, y = last[i, K.SEQ_X] * 1000.0, last[i, K.SEQ_Y] * 1000.0
            if not (np.isfinite(x) and np.isfinite(y)):
                continue
            alive.add(agent)
            trail = self.trails.setdefault(agent, deque(maxlen=self.trail_ticks))
            trail.append([_r(x), _r(y)])
            rec = by_id.get(agent, {})
            item = {"id": agent, "type": TYPE_NAMES.get(int(win.type_codes[i]), "unknown"), "x": _r(x), "y": _r(y),
                    "heading": round(float(last[i, K.SEQ_HEADING]), 1), "speed_kt": round(float(last[i, K.SEQ_SPEED]), 1),
                    "track": list(trail), "modes": _modes(rec)}
            item.update({k: str(rec[k]) for k in TEXT_FIELDS if rec.get(k) is not None})
            out.append(item)
        for agent in [a for a in self.trails if a not in alive]:
            del self.trails[agent]
        return out

    def _fold_alerts(self, t: int, events: Sequence[Mapping]) -> List[dict]:
        for ev in events:
            a = self.alerts.setdefault(int(ev["id"]), {})
            a.update({k: ev[k] for k in ALERT_FIELDS if ev.get(k) is not None})
            a.update(x=ev.get("x_m"), y=ev.get("y_m"))
            closed = ev.get("event") == "close"
            a.update(state="closed" if closed else "open", closed_t=int(ev["t"]) if closed else None)
        for aid in [i for i, a in self.alerts.items() if a["closed_t"] is not None and t - a["closed_t"] > self.closed_keep_s]:
            del self.alerts[aid]
        return [{**a, "lead_s": int(a["t_conflict"]) - t if a.get("t_conflict") is not None else None}
                for _, a in sorted(self.alerts.items())]

    def snapshot(self, win: Window, records: Sequence[Mapping], alert_events: Optional[Sequence[Mapping]] = None) -> dict:
        """The snapshot of one tick.

        Args:
            win: the tick's window (every tracked agent).
            records: the tick's prediction records (:func:`~descent_pyg.live.output.prediction_records`).
            alert_events: the alert records emitted during this tick (open / update / close).
        """
        self.seq += 1
        t = int(win.t)
        return {"t": t, "time": iso_time(t), "seq": self.seq, "agents": self._agents(win, records),
                "alerts": self._fold_alerts(t, alert_events or ())}

"""State-based runway safety logic: incursion alerts from current position, speed and heading only.

In the manner of ASDE-X Safety Logic and runway status lights (RWSL), no trajectory is learned or predicted:
each tick, every agent's position now and one and two seconds before (its velocity, and whether a roll gains
speed) is set against the runway zones (:mod:`descent_pyg.live.zones`), and an alert is raised where a runway is
*in use* by one agent (:func:`~descent_pyg.live.zones.uses` at this second: on its strip, on short final, taking
off on a crossing runway towards the intersection, or landing on one with the other agent at that intersection)
and another, not on the strip, is about to enter it:

- *committed*: it closes on the strip edge so fast that stopping short of it would take a deceleration of
  at least ``caution_decel_mps2`` (caution) or ``warning_decel_mps2`` (warning). Taxi traffic that will hold
  short brakes for its hold line, which lies before the strip edge, so it never needs more than its own
  braking (the simulator's 1.0–1.5 m/s², a normal taxi deceleration); an agent that misses its hold-short
  keeps taxi speed and crosses both thresholds seconds before the edge;
- *moving off a hold*: it stood still (below ``STOPPED_MPS``) within ``hold_zone_m`` of the strip in the last
  ``held_memory_s`` seconds and now closes on the strip at ``moving_mps`` or more: caution at once, warning once
  it would reach the edge within ``warning_tau_s`` at its closing speed. Compliant traffic leaves a hold
  line only when the runway is free, i.e. not while the runway is in use;
- *arrival on final*: the entrant is on short final (it occupies the runway's final zone) while another agent
  is on the strip: warning at once (the final zone is about 13 s from the threshold).

Pairs where one agent has passed the other on the runway and runs away from it are not in conflict
(:func:`~descent_pyg.live.zones.apart_on_runway`). Stages: ``caution`` and ``warning``
(:data:`~descent_pyg.live.alerts.CAUTION`, :data:`~descent_pyg.live.alerts.WARNING`); a caution has
probability ``0.5``, a warning ``1.0``, so the same episode tracker and the same matching score it.
The thresholds are the fields of :class:`StateLogicConfig`, justified in docs/alerts.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, List, Tuple

import numpy as np

from descent_pyg.live.alerts import CAUTION, INCURSION, WARNING, AlertTracker, Candidate
from descent_pyg.live.config import LiveConfig
from descent_pyg.live.predict import TickPrediction
from descent_pyg.live.zones import RunwayZones, apart_on_runway, axis_coords, crossing_stretch, runway_use, uses

STOPPED_MPS = 0.5
STAGE_PROB = {CAUTION: 0.5, WARNING: 1.0}


@dataclass(frozen=True)
class StateLogicConfig:
    """Thresholds of the state logic (m, s, m/s, m/s²); see the module docstring and docs/alerts.md."""

    approach_zone_m: float = 150.0
    caution_decel_mps2: float = 1.5
    warning_decel_mps2: float = 2.5
    hold_zone_m: float = 80.0
    held_memory_s: int = 60
    warning_tau_s: float = 8.0


class StateLogicEngine:
    """Incursion alerts from each tick's current states (same tracker and records as an ``AlertEngine``).

    Args:
        zones: the airport's runway zones.
        tracker: the episode tracker.
        cfg: live settings (zones, ``moving_mps``).
        logic: the state-logic thresholds.
    """

    def __init__(self, zones: RunwayZones, tracker: AlertTracker, cfg: LiveConfig,
                 logic: StateLogicConfig = StateLogicConfig()) -> None:
        self.zones, self.tracker, self.cfg, self.logic = zones, tracker, cfg, logic
        self.last_t = None
        self._held: Dict[tuple, int] = {}  # (agent id, runway) -> last second it stood in the hold zone
        self._before: Dict[int, Tuple[int, np.ndarray]] = {}  # agent id -> (tick, its position one second before it)

    def _recent(self, pred: TickPrediction) -> np.ndarray:
        """``[B, 3, 2]``: each agent's position two seconds before, one second before, and now, so that its speed
        change along a runway tells a take-off from a landing (:func:`~descent_pyg.live.zones.runway_use`); an
        agent first seen at the previous tick or later is taken at constant velocity."""
        t = int(pred.t)
        two = 2.0 * pred.prev - pred.pos  # [B, 2] constant velocity
        for b, g in enumerate(pred.agent_ids.tolist()):
            seen = self._before.get(int(g))
            if seen is not None and seen[0] == t - 1:
                two[b] = seen[1]
        self._before = {int(g): (t, pred.prev[b].copy()) for b, g in enumerate(pred.agent_ids.tolist())}
        return np.stack([two, pred.prev, pred.pos], 1)

    def candidates(self, pred: TickPrediction) -> List[Candidate]:
        """The tick's incursion candidates (entrant and user per runway, with their stage)."""
        recent = self._recent(pred)  # [B, 3, 2]
        if pred.num_agents < 2 or len(self.zones) == 0:
            return []
        occ_t, via = (a[..., 2:] for a in runway_use(recent, self.zones, self.cfg))  # [B, R, 1], [B, R, R, 1]: now
        along_t, cross_t, v_t = axis_coords(recent, self.zones)  # [B, R, 3]
        near = crossing_stretch(along_t[..., 2:], self.zones)  # [B, R, R, 1]
        occ = occ_t[..., 0]  # [B, R]
        along, cross, v_along, cross_prev = along_t[..., 2], cross_t[..., 2], v_t[..., 2], cross_t[..., 1]  # [B, R]
        gap = cross - self.cfg.runway_half_width_m  # [B, R] m to the strip edge (<= 0 on the strip)
        closing = cross_prev - cross  # [B, R] m/s towards the centreline
        lo, hi = self.zones.paved[:, 0], self.zones.paved[:, 1]
        beside = (along >= lo - self.cfg.runway_half_width_m) & (along <= hi + self.cfg.runway_half_width_m)
        strip = occ & (gap <= 0) & beside
        out: List[Candidate] = []
        for r in range(len(self.zones)):
            users = np.flatnonzero(occ[:, r] | via[:, r, :, 0].any(1))
            if len(users) == 0:
                continue
            for e in range(pred.num_agents):
                stage = self._stage(pred, e, r, gap[e, r], closing[e, r], beside[e, r], occ[e, r], strip[e, r])
                if stage is None:
                    continue
                for u in users:
                    if u == e or (occ[e, r] and not strip[u, r]) or not uses(occ_t[u], via[u], near[e])[r, 0]:
                        continue  # u not on the strip (e on final), or u's crossing runway meets r away from e
                    if apart_on_runway(along[e, r], v_along[e, r], along[u, r], v_along[u, r], self.cfg):
                        continue
                    pair = tuple(sorted((int(pred.agent_ids[e]), int(pred.agent_ids[u]))))
                    out.append(Candidate(INCURSION, pair, self.zones.names[r], STAGE_PROB[stage],
                                         self._lead(gap[e, r], closing[e, r]), pred.pos[e].copy(), stage))
        return out

    def _stage(self, pred: TickPrediction, e: int, r: int, gap: float, closing: float, beside: bool,
               occ: bool, strip: bool):
        """The stage an entrant ``e`` of runway ``r`` warrants now, or ``None``."""
        lg, key = self.logic, (int(pred.agent_ids[e]), r)
        if strip:
            return None
        if occ:  # on short final, not yet over the strip
            return WARNING
        if not beside or not 0.0 < gap <= lg.approach_zone_m:
            self._held.pop(key, None)
            return None
        if pred.speed_mps[e] < STOPPED_MPS and gap <= lg.hold_zone_m:
            self._held[key] = int(pred.t)
        if closing < self.cfg.moving_mps:
            return None
        need = closing * closing / (2.0 * gap)  # deceleration that would stop it at the strip edge
        if need >= lg.warning_decel_mps2:
            return WARNING
        held = int(pred.t) - self._held.get(key, -10**12) <= lg.held_memory_s
        if held:
            return WARNING if gap / closing <= lg.warning_tau_s else CAUTION
        return CAUTION if need >= lg.caution_decel_mps2 else None

    @staticmethod
    def _lead(gap: float, closing: float) -> int:
        """Seconds to the strip edge at the current closing speed (0 on the strip or on final)."""
        return int(round(gap / closing)) if gap > 0 and closing > 0 else 0

    def __call__(self, pred: TickPrediction) -> None:
        self.tracker.update(int(pred.t), self.candidates(pred))
        self.last_t = int(pred.t)

    def finish(self) -> None:
        if self.last_t is not None:
            self.tracker.close_all(self.last_t)

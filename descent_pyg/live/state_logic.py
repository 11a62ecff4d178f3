"""State-based runway safety logic: incursion alerts from current position, speed and heading only.

In the manner of ASDE-X Safety Logic and runway status lights (RWSL), no trajectory is learned or predicted:
each tick, every agent's position now and one and two seconds before (its velocity, and whether a roll gains
speed) is set against the runway zones (:mod:`descent_pyg.live.zones`), and an alert is raised where a runway is
*in use* by one agent (:func:`~descent_pyg.live.zones.uses` at this second: on its strip, on short final, taking
off on a crossing runway towards the intersection, or landing on one with the other agent at that intersection)
and another, not on the strip, is about to enter it. A taxiing agent that is itself about to enter a runway
(it closes on its strip so fast that stopping at the edge would take ``caution_decel_mps2``:
:meth:`StateLogicEngine._entering`) puts that runway in use for every other entrant too, so two agents entering one
runway at once (a departure lining up while another crosses downfield) alert before either is on it, as they would
a second later with one of them on the strip (where ``entering_together``; the simulator keeps each runway to one
user at a time, while a tower that clears two crossings of one runway at once would switch it off).
An entrant's stage:

- *committed*: it closes on the strip edge so fast that stopping short of it would take a deceleration of
  at least ``caution_decel_mps2`` (caution) or ``warning_decel_mps2`` (warning), or it needed
  ``caution_decel_mps2`` a second ago and has not braked since (by ``braking_mps2``: warning). Taxi traffic that
  will hold short brakes for its hold line, which lies before the strip edge, from the second the line demands
  it, so it never needs more than its own braking (the simulator's 1.0–1.5 m/s², a normal taxi deceleration)
  and always slows once it needs that much; an agent that misses its hold-short keeps taxi speed and crosses
  these thresholds seconds before the edge. The map's holding position on its way
  (:class:`~descent_pyg.maps.runway_holds.RunwayHolds`) adds a caution where stopping there needs
  ``caution_decel_mps2``;
- *moving off a hold*: it stood still (below ``STOPPED_MPS``) within ``hold_zone_m`` of the strip of the runway
  in use in the last ``held_memory_s`` seconds and now closes on it at ``moving_mps`` or more: caution at once,
  warning once it would reach the edge within ``warning_tau_s`` at its closing speed, or as soon as it has
  moved ``held_moved_m`` towards the runway if it stood at a holding position of the map (within
  ``held_at_line_m``). Compliant traffic leaves a hold line only when the runway is free, i.e. not while the
  runway is in use;
- *leaving a holding position* (where ``left_hold_caution``): it stood at a holding position of the map in the last
  ``held_memory_s`` seconds, whether the runway was in use then or not, and has moved ``held_moved_m`` towards the
  runway now in use: caution (a runway is often seen in use only once an arrival appears on short final, seconds
  after an entrant that should have waited for it has gone);
- *past a holding position* (where ``passed_hold_m`` > 0): it closes on the strip of the runway in use within
  ``passed_hold_m`` past a holding position of the map on its way (:meth:`~descent_pyg.maps.runway_holds.RunwayHolds.passed`),
  at ``passed_hold_max_mps`` or less and not braking (its speed fell by less than ``braking_mps2`` over the last
  second): caution. An aircraft that creeps on at a few m/s never needs firm braking to stop, so the rules above see
  it only at the strip edge; compliant traffic also stops past a map holding position at times, but it brakes to do
  so, or taxis on faster than a creeper (docs/alerts.md), so the rule is limited to slow agents that keep or gain
  speed, and it raises no warning;
- *arrival on final*: the entrant is on short final (it occupies the runway's final zone) while another agent
  is on the strip: warning at once (the final zone is about 13 s from the threshold).

An aircraft ``AIRBORNE_FT`` or more above the ground altitude of the feed is not an entrant of a runway it does not
occupy, and uses no runway crossing its own (a departure after lift-off overflies them; the simulator's departures
release them at 15 m); climbing there (by ``CLIMBING_FTPS`` or more over the last second) it uses no runway at all,
its own included: a departure climbing out over its runway is no conflict for traffic crossing under or behind it,
as the simulator's departures release their runway at 15 m, while an arrival on final descends and stays a user.
Pairs where one agent has passed the other on the runway and runs away from it are not in conflict
(:func:`~descent_pyg.live.zones.apart_on_runway`). Stages: ``caution`` and ``warning``
(:data:`~descent_pyg.live.alerts.CAUTION`, :data:`~descent_pyg.live.alerts.WARNING`); a caution has
probability ``0.5``, a warning ``1.0``, so the same episode tracker and the same matching score it. An episode
opens at the first tick that raises it (``confirm_ticks`` 1, against 2 for conflicts predicted from modes, which
flicker with the modes): each rule already reads two or three seconds of measured positions.
The thresholds are the fields of :class:`StateLogicConfig`, justified in docs/alerts.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, List, Optional, Tuple

import numpy as np

from descent_pyg.live.alerts import CAUTION, INCURSION, WARNING, AlertTracker, Candidate
from descent_pyg.live.config import LiveConfig
from descent_pyg.live.predict import TickPrediction
from descent_pyg.live.zones import RunwayZones, apart_on_runway, axis_coords, crossing_stretch, runway_use, uses
from descent_pyg.maps.runway_zones import VIA_NONE
from descent_pyg.maps.runway_holds import RunwayHolds

STOPPED_MPS = 0.5
# Above this altitude (ft above the field) an aircraft is airborne: the simulator's departures release the runways they
# overfly at 15 m (49 ft) after lift-off.
AIRBORNE_FT = 50.0
# Gaining this much altitude (ft) over the last second, airborne, an aircraft climbs out: take-offs climb at 25-50 ft/s
# (1,500-3,000 ft/min), arrivals descend, and the feed's altitude of a level aircraft moves by less.
CLIMBING_FTPS = 5.0
STAGE_PROB = {CAUTION: 0.5, WARNING: 1.0}


def _stopping_decel(speed_sq: np.ndarray, dist_m: np.ndarray) -> np.ndarray:
    """The deceleration (m/s²) that stops a speed whose square is ``speed_sq`` (m²/s²) within ``dist_m``."""
    return speed_sq / (2.0 * dist_m)


@dataclass(frozen=True)
class StateLogicConfig:
    """Thresholds of the state logic (m, s, m/s, m/s²); see the module docstring and docs/alerts.md."""

    approach_zone_m: float = 150.0
    caution_decel_mps2: float = 1.5
    warning_decel_mps2: float = 2.5
    hold_zone_m: float = 80.0
    held_memory_s: int = 60
    warning_tau_s: float = 8.0
    held_at_line_m: float = 6.0
    held_moved_m: float = 3.0
    hold_corridor_m: float = 15.0
    hold_min_gap_m: float = 10.0
    braking_mps2: float = 0.5
    left_hold_caution: bool = True
    passed_hold_m: float = 20.0
    passed_hold_max_mps: float = 5.0
    entering_together: bool = True
    confirm_ticks: int = 1


class StateLogicEngine:
    """Incursion alerts from each tick's current states (same tracker and records as an ``AlertEngine``).

    Args:
        zones: the airport's runway zones.
        tracker: the episode tracker.
        cfg: live settings (zones, ``moving_mps``).
        logic: the state-logic thresholds.
        holds: the airport's holding positions (:meth:`for_airfield`); without them only the strip-edge rules apply.
        ground_ft: the altitude (ft) the feed reports on the ground (the data's lowest altitude: the feed's
            altitudes need not be above the field), from which ``AIRBORNE_FT`` counts.
    """

    def __init__(self, zones: RunwayZones, tracker: AlertTracker, cfg: LiveConfig,
                 logic: StateLogicConfig = StateLogicConfig(), holds: Optional[RunwayHolds] = None,
                 ground_ft: float = 0.0) -> None:
        self.zones, self.tracker, self.cfg, self.logic, self.holds = zones, tracker, cfg, logic, holds
        self.ground_ft = ground_ft
        self.last_t = None
        # (agent id, runway) -> (last second it stood in the hold zone of the runway in use, its gap to the strip
        # edge then, whether at a holding position)
        self._held: Dict[tuple, Tuple[int, float, bool]] = {}
        # agent id -> (tick, its position one second before it, its altitude at the tick, ft)
        self._before: Dict[int, Tuple[int, np.ndarray, float]] = {}
        # (agent id, runway) -> (last second it stood at a holding position of the runway, in use or not, its gap then)
        self._stood: Dict[tuple, Tuple[int, float]] = {}

    @classmethod
    def for_airfield(cls, airfield: object, zones: RunwayZones, tracker: AlertTracker, cfg: LiveConfig,
                     ground_ft: float, logic: StateLogicConfig = StateLogicConfig()) -> "StateLogicEngine":
        """The state logic of an airfield, with the holding positions of its map (within ``approach_zone_m`` of a
        strip) and the feed's ground altitude ``ground_ft``."""
        holds = RunwayHolds.from_points(airfield.hold_line_xy, zones, cfg.runway_half_width_m, logic.approach_zone_m)
        return cls(zones, tracker, cfg, logic, holds, ground_ft)

    def _recent(self, pred: TickPrediction) -> Tuple[np.ndarray, np.ndarray]:
        """``[B, 3, 2]``: each agent's position two seconds before, one second before, and now, so that its speed
        change along a runway tells a take-off from a landing (:func:`~descent_pyg.live.zones.runway_use`); an
        agent first seen at the previous tick or later is taken at constant velocity. And ``[B]``: the altitude (ft)
        each gained since the previous tick (0 for one not seen then)."""
        t = int(pred.t)
        two = 2.0 * pred.prev - pred.pos  # [B, 2] constant velocity
        gain = np.zeros(pred.num_agents)
        for b, g in enumerate(pred.agent_ids.tolist()):
            seen = self._before.get(int(g))
            if seen is not None and seen[0] == t - 1:
                two[b], gain[b] = seen[1], float(pred.alt_ft[b]) - seen[2]
        self._before = {int(g): (t, pred.prev[b].copy(), float(pred.alt_ft[b])) for b, g in enumerate(pred.agent_ids.tolist())}
        return np.stack([two, pred.prev, pred.pos], 1), gain

    def candidates(self, pred: TickPrediction) -> List[Candidate]:
        """The tick's incursion candidates (entrant and user per runway, with their stage)."""
        recent, climb = self._recent(pred)  # [B, 3, 2], [B] ft
        if pred.num_agents == 0 or len(self.zones) == 0:
            return []
        occ_t, via = (a[..., 2:] for a in runway_use(recent, self.zones, self.cfg))  # [B, R, 1], [B, R, R, 1]: now
        along_t, cross_t, v_t = axis_coords(recent, self.zones)  # [B, R, 3]
        near = crossing_stretch(along_t[..., 2:], self.zones)  # [B, R, R, 1]
        occ = occ_t[..., 0]  # [B, R]
        along, cross, v_along, cross_prev = along_t[..., 2], cross_t[..., 2], v_t[..., 2], cross_t[..., 1]  # [B, R]
        gap = cross - self.cfg.runway_half_width_m  # [B, R] m to the strip edge (<= 0 on the strip)
        closing = cross_prev - cross  # [B, R] m/s towards the centreline
        closing_before = cross_t[..., 0] - cross_prev  # [B, R] the second before
        airborne = pred.alt_ft - self.ground_ft >= AIRBORNE_FT  # [B]
        via = np.where(airborne[:, None, None, None], VIA_NONE, via)  # a take-off no longer uses what it overflies
        climbing = airborne & (climb >= CLIMBING_FTPS)  # [B] a departure after lift-off uses no runway
        lo, hi = self.zones.paved[:, 0], self.zones.paved[:, 1]
        beside = (along >= lo - self.cfg.runway_half_width_m) & (along <= hi + self.cfg.runway_half_width_m)
        strip = occ & (gap <= 0) & beside
        creeping = self._creeping(recent)  # [B]
        self._remember_standing(pred, gap, beside)
        if pred.num_agents < 2:
            return []
        entering = self._entering(gap, closing, beside, occ, airborne)  # [B, R]
        out: Dict[tuple, Candidate] = {}
        for r in range(len(self.zones)):
            users = np.flatnonzero((occ[:, r] | via[:, r, :, 0].any(1) | entering[:, r]) & ~climbing)
            if len(users) == 0:
                continue
            for e in range(pred.num_agents):
                if airborne[e] and not occ[e, r]:
                    continue  # a departure after lift-off overflies the runway
                stage = self._stage(pred, e, r, gap[e, r], closing[e, r], closing_before[e, r], beside[e, r], occ[e, r],
                                    strip[e, r], creeping[e])
                if stage is None:
                    continue
                for u in users:
                    if u == e or (occ[e, r] and not strip[u, r]):
                        continue  # u not on the strip (e on final)
                    if not entering[u, r] and not uses(occ_t[u], via[u], near[e])[r, 0]:
                        continue  # u's crossing runway meets r away from e
                    if not entering[u, r] and apart_on_runway(along[e, r], v_along[e, r], along[u, r], v_along[u, r],
                                                              self.cfg):
                        continue  # one has passed the other on the runway (an entering agent is not yet on it)
                    pair = tuple(sorted((int(pred.agent_ids[e]), int(pred.agent_ids[u]))))
                    c = Candidate(INCURSION, pair, self.zones.names[r], STAGE_PROB[stage],
                                  self._lead(gap[e, r], closing[e, r]), pred.pos[e].copy(), stage,
                                  self.logic.confirm_ticks)
                    kept = out.get(c.key)  # two agents entering together are each the other's user
                    if kept is None or (c.prob, -c.step) > (kept.prob, -kept.step):
                        out[c.key] = c
        return list(out.values())

    def _stage(self, pred: TickPrediction, e: int, r: int, gap: float, closing: float, closing_before: float,
               beside: bool, occ: bool, strip: bool, creeping: bool):
        """The stage an entrant ``e`` of runway ``r`` warrants now, or ``None``. ``closing`` and ``closing_before``:
        its speed towards the centreline over the last second and the second before (m/s); ``creeping``: it moves at
        ``passed_hold_max_mps`` or less and has not braked over the last second (:meth:`_creeping`)."""
        lg, key = self.logic, (int(pred.agent_ids[e]), r)
        if strip:
            return None
        if occ:  # on short final, not yet over the strip
            return WARNING
        if not beside or not 0.0 < gap <= lg.approach_zone_m:
            self._held.pop(key, None)
            return None
        if pred.speed_mps[e] < STOPPED_MPS and gap <= lg.hold_zone_m:
            at_line = self.holds is not None and self.holds.nearest(r, pred.pos[e]) <= lg.held_at_line_m
            self._held[key] = (int(pred.t), gap, at_line)
        if closing < self.cfg.moving_mps:
            return None
        since, stood_gap, at_line = self._held.get(key, (-10**12, 0.0, False))
        held = int(pred.t) - since <= lg.held_memory_s
        if held and at_line and gap <= stood_gap - lg.held_moved_m:
            return WARNING  # it waited at the holding position of the runway in use, and now goes
        need = _stopping_decel(closing * closing, gap)  # deceleration that would stop it at the strip edge
        need_before = _stopping_decel(closing_before * closing_before, gap + closing)  # the same, a second ago
        if need >= lg.warning_decel_mps2:
            return WARNING
        if need_before >= lg.caution_decel_mps2 and closing_before - closing < lg.braking_mps2:
            return WARNING  # it needed more than a normal taxi braking a second ago, and has not braked since
        if held:
            return WARNING if gap / closing <= lg.warning_tau_s else CAUTION
        if need >= lg.caution_decel_mps2 or self._hold_line_need(pred, e, r) >= lg.caution_decel_mps2:
            return CAUTION
        stood = self._stood.get(key)
        if stood is not None and int(pred.t) - stood[0] <= lg.held_memory_s and gap <= stood[1] - lg.held_moved_m:
            return CAUTION  # it left a holding position, and the runway it goes to is in use
        if lg.passed_hold_m > 0 and creeping and self.holds is not None and self.holds.passed(
                r, pred.pos[e], pred.pos[e] - pred.prev[e], lg.hold_corridor_m, lg.passed_hold_m):
            return CAUTION  # it creeps on past the holding position of the runway in use
        return None

    def _entering(self, gap: np.ndarray, closing: np.ndarray, beside: np.ndarray, occ: np.ndarray,
                  airborne: np.ndarray) -> np.ndarray:
        """``[B, R]`` bool: a taxiing agent (on no runway, not airborne) beside runway ``r`` within
        ``approach_zone_m`` of its strip, closing on it at ``moving_mps`` or more so fast that stopping at the strip
        edge would take ``caution_decel_mps2`` or more: it will be on the strip in seconds, whatever it does now.
        ``gap``, ``closing``, ``beside``, ``occ``: ``[B, R]`` as in :meth:`candidates`; ``airborne``: ``[B]``."""
        if not self.logic.entering_together:
            return np.zeros(gap.shape, dtype=bool)
        with np.errstate(divide="ignore", invalid="ignore"):
            need = np.where(gap > 0.0, _stopping_decel(closing * closing, gap), 0.0)  # [B, R] m/s²
        taxiing = ~occ.any(1) & ~airborne  # [B]
        return (taxiing[:, None] & beside & (gap > 0.0) & (gap <= self.logic.approach_zone_m)
                & (closing >= self.cfg.moving_mps) & (need >= self.logic.caution_decel_mps2))

    def _creeping(self, recent: np.ndarray) -> np.ndarray:
        """``[B]`` bool: moving at ``passed_hold_max_mps`` or less over the last second, and slower by less than
        ``braking_mps2`` than over the second before. ``recent``: ``[B, 3, 2]`` as from :meth:`_recent`."""
        step = np.diff(recent, axis=1)  # [B, 2, 2] the last two seconds' displacements
        speed = np.hypot(step[..., 0], step[..., 1])  # [B, 2] m/s
        return (speed[:, 1] <= self.logic.passed_hold_max_mps) & (speed[:, 0] - speed[:, 1] < self.logic.braking_mps2)

    def _remember_standing(self, pred: TickPrediction, gap: np.ndarray, beside: np.ndarray) -> None:
        """Note the agents standing at a holding position of the map (within ``held_at_line_m``, ``hold_zone_m`` of
        the strip), whether the runway is in use or not, and forget what is older than ``held_memory_s``.
        ``gap``, ``beside``: ``[B, R]`` as in :meth:`candidates`."""
        lg, t = self.logic, int(pred.t)
        if not lg.left_hold_caution or self.holds is None:
            return
        standing = (pred.speed_mps < STOPPED_MPS)[:, None] & beside & (gap > 0.0) & (gap <= lg.hold_zone_m)  # [B, R]
        for e, r in zip(*np.nonzero(standing)):
            if self.holds.nearest(int(r), pred.pos[e]) <= lg.held_at_line_m:
                self._stood[(int(pred.agent_ids[e]), int(r))] = (t, float(gap[e, r]))
        for key in [k for k, (since, _) in self._stood.items() if t - since > lg.held_memory_s]:
            del self._stood[key]

    def _hold_line_need(self, pred: TickPrediction, e: int, r: int) -> float:
        """The deceleration (m/s²) that would stop agent ``e`` at the holding position on its way onto runway ``r``
        (0 where the map has none ahead of it, or it is within ``hold_min_gap_m`` of it)."""
        if self.holds is None:
            return 0.0
        vel = pred.pos[e] - pred.prev[e]  # [2] m/s
        hold = self.holds.on_way(r, pred.pos[e], vel, self.logic.hold_corridor_m)
        if hold is None or hold[0] < self.logic.hold_min_gap_m:
            return 0.0
        return float(_stopping_decel(vel @ vel, hold[0]))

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

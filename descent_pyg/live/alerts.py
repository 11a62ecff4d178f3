"""Alerts from predicted modes: separation and runway incursion, merged into episodes that open, update and close.

Each agent's modes are independent draws with their probabilities; a pair's conflict probability is
``sum_ab p_a q_b [mode pair (a, b) conflicts]``:

- *separation*: the two agents within their class minimum (:func:`~descent_pyg.live.zones.separation_minima`)
  at the same future second; at least one of them is moving now, and a pair already that close opens no
  new alert (an open one stays open while the conflict lasts);
- *runway incursion*: one agent (the entrant) is predicted to occupy a runway that it does not occupy now
  (:func:`~descent_pyg.live.zones.occupancy`: the strip, or short final) while the other uses it at the
  same second at the entrant's place (:func:`~descent_pyg.live.zones.uses`: occupies it, or takes off on a
  runway crossing it and has not passed the intersection yet, or lands on one with the entrant at that
  intersection, :func:`~descent_pyg.live.zones.crossing_stretch`), unless at that second one of the two has passed the
  other on the runway and runs away from it (:func:`~descent_pyg.live.zones.apart_on_runway`); where both
  could be the entrant, the more probable one (on a tie the later one).

The conflict time and place are those of the most probable conflicting mode pair (the entrant's
position for an incursion). An episode opens once a conflict has been predicted at ``confirm_ticks``
consecutive ticks with its conflict at most ``max_lead_s`` ahead; an incursion waits until its entrant moves
(``entrant_moving_mps``). An episode is updated when its probability moves by ``update_probability`` or its
conflict time by ``update_time_s``, and closed after ``clear_ticks`` ticks without a candidate.

Stages: an episode opens as a ``caution`` and becomes a ``warning`` (once, never back) at the first tick whose
candidate is a warning: a candidate's own ``stage`` where its source sets one (the state logic), else
``warning`` from a joint probability of ``warning_probability`` (:data:`WARNING_PROBABILITY`). Records carry
``stage``; the escalation is an ``update``. The false-alert rate an operator hears is the warnings' rate.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Dict, List, Mapping, Optional, Set, Tuple

import numpy as np

from descent_pyg.core.geodesy import AirportFrame
from descent_pyg.live.config import LiveConfig
from descent_pyg.live.output import iso_time
from descent_pyg.live.predict import TickPrediction
from descent_pyg.live.zones import (RunwayZones, apart_on_runway, axis_coords, crossing_stretch, runway_use,
                                    separation_minima, uses)

SEPARATION, INCURSION = "separation", "runway_incursion"
KINDS = (SEPARATION, INCURSION)
CAUTION, WARNING = "caution", "warning"
STAGES = (CAUTION, WARNING)
# A caution becomes a warning from this joint conflict probability, chosen from the operating curves (docs/alerts.md,
# "Measured"; 10 compliant and 2-3 error-injected simulated hours per airport, trained KMDW / KSFO checkpoints). No
# threshold reaches 1 false warning per hour, so runway-incursion alerts come from the state logic by default (0.0 /
# 0.3 false warnings per hour) and this threshold serves the separation alerts: at 0.95, 19.9 / 17.6 false
# separation warnings per hour at KMDW / KSFO with recall before onset 0.51 / 0.63; at 1.0, 11.6 / 10.1 with 0.43 /
# 0.50; at 0.8, 41.7 / 34.2 with 0.66 / 0.67. With --incursion-alerts predictor, 0.95 gives 7.9 / 5.2 false
# incursion warnings per hour.
WARNING_PROBABILITY = 0.95
Key = Tuple[str, Tuple[int, int], str]


@dataclass
class Candidate:
    """A predicted conflict at one tick (``step``: seconds ahead; ``xy``: place, m; ``confirm_ticks``: consecutive
    ticks it must be raised at before an episode opens, ``None``: the tracker's ``confirm_ticks``)."""

    kind: str
    agents: Tuple[int, int]
    runway: str
    prob: float
    step: int
    xy: np.ndarray
    stage: Optional[str] = None
    confirm_ticks: Optional[int] = None

    @property
    def key(self) -> Key:
        return (self.kind, self.agents, self.runway)


def _paths(pred: TickPrediction) -> np.ndarray:
    """``[B, k, F+2, 2]``: previous position, position now, then the modes."""
    b, k = pred.modes.shape[:2]
    head = np.broadcast_to(np.stack([pred.prev, pred.pos], 1)[:, None], (b, k, 2, 2))
    return np.concatenate([head, pred.modes], axis=2)


def _best(hit: np.ndarray, joint: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Per pair: conflict probability and the first conflicting step of the most probable pair.

    Shapes: hit ``[P, k, k, T]``, joint ``[P, k, k]`` -> ``[P]``, ``[P]``.
    """
    any_hit = hit.any(-1)
    prob = (joint * any_hit).sum((1, 2))
    flat = np.where(any_hit, joint, -1.0).reshape(len(joint), -1).argmax(1)
    p_idx = np.arange(len(joint))
    a, b = np.unravel_index(flat, joint.shape[1:])
    return prob, hit[p_idx, a, b].argmax(-1)


def separation_candidates(pred: TickPrediction, cfg: LiveConfig, open_keys: Set[Key]) -> List[Candidate]:
    """Pairs predicted within their separation minimum (steps 1..F)."""
    n = pred.num_agents
    if n < 2:
        return []
    iu, ju = np.triu_indices(n, 1)
    path = _paths(pred)[:, :, 1:]  # [B, k, F+1, 2], step 0 = now
    dmin = separation_minima(pred.type_codes, cfg)[iu, ju]  # [P]
    now = np.linalg.norm(pred.pos[iu] - pred.pos[ju], axis=-1)
    moving = (pred.speed_mps[iu] >= cfg.moving_mps) | (pred.speed_mps[ju] >= cfg.moving_mps)
    lo, hi = path.min((1, 2)), path.max((1, 2))  # [B, 2] boxes around every mode
    reach = ((lo[iu] - dmin[:, None] <= hi[ju]) & (lo[ju] - dmin[:, None] <= hi[iu])).all(1)
    out = []
    for p in np.flatnonzero(moving & reach):
        i, j = iu[p], ju[p]
        key = (SEPARATION, tuple(sorted((int(pred.agent_ids[i]), int(pred.agent_ids[j])))), "")
        if now[p] < dmin[p] and key not in open_keys:
            continue
        d = np.linalg.norm(path[i][:, None, 1:] - path[j][None, :, 1:], axis=-1)  # [k, k, F]
        hit = (d < dmin[p])[None]
        if not hit.any():
            continue
        prob, step = _best(hit, (pred.probs[i][:, None] * pred.probs[j][None, :])[None])
        if prob[0] >= cfg.min_probability:
            s = int(step[0])
            xy = 0.5 * (_mode_point(pred, path, i, j, s, 0) + _mode_point(pred, path, i, j, s, 1))
            out.append(Candidate(SEPARATION, key[1], "", float(prob[0]), s + 1, xy))
    return out


def _mode_point(pred: TickPrediction, path: np.ndarray, i: int, j: int, s: int, which: int) -> np.ndarray:
    """Position at future step ``s+1`` of the most probable mode of agent i (which=0) or j (which=1)."""
    agent = i if which == 0 else j
    return path[agent, int(np.argmax(pred.probs[agent])), s + 1]


def incursion_candidates(pred: TickPrediction, zones: RunwayZones, cfg: LiveConfig, open_keys: Set[Key]) -> List[Candidate]:
    """Pairs with one agent predicted to enter a runway while the other uses it at the same second.

    The entrant occupies the runway at that second and not now; the other agent uses it then at the entrant's
    place (:func:`~descent_pyg.live.zones.uses`: on it, or taking off on a crossing runway before the intersection,
    or landing on one with the entrant on the intersection's stretch). An open episode goes on while its conflict is predicted, entrant on
    the runway or not.
    """
    if pred.num_agents < 2 or len(zones) == 0:
        return []
    path = _paths(pred)
    occ, via = (a[..., 1:] for a in runway_use(path, zones, cfg))  # [B, k, R, F+1], [B, k, R, R, F+1]; step 0 = now
    along, _, v_along = (a[..., 1:] for a in axis_coords(path, zones))  # [B, k, R, F+1]
    near = crossing_stretch(along, zones)  # [B, k, R, R, F+1]
    out = []
    for r in range(len(zones)):
        users = np.flatnonzero((occ[:, :, r] | via[:, :, r].any(2)).any((1, 2)))
        if len(users) < 2 or not occ[users, :, r].any():
            continue
        on_now = occ[:, :, r, 0].any(1)  # [B]
        iu, ju = np.triu_indices(len(users), 1)
        ai, aj = users[iu], users[ju]
        keys = [(INCURSION, tuple(sorted((int(pred.agent_ids[i]), int(pred.agent_ids[j])))), zones.names[r])
                for i, j in zip(ai.tolist(), aj.tolist())]
        is_open = np.array([k in open_keys for k in keys], dtype=bool)
        # [P, k, k, F+1] per pair and mode pair: i enters while j uses it, and j enters while i uses it; an
        # agent on the runway now is not entering it (unless the pair's episode is open already)
        apart = apart_on_runway(along[ai, :, r][:, :, None], v_along[ai, :, r][:, :, None],
                                along[aj, :, r][:, None], v_along[aj, :, r][:, None], cfg)  # [P, k, k, F+1]
        occ_i, occ_j = occ[ai, :, r][:, :, None], occ[aj, :, r][:, None]
        j_uses = uses(occ_j, via[aj, :, r][:, None], near[ai, :, r][:, :, None])  # at i's place: [P, k, k, F+1]
        i_uses = uses(occ_i, via[ai, :, r][:, :, None], near[aj, :, r][:, None])  # at j's place
        i_in = occ_i & j_uses & ~(apart & occ_j) & (is_open | ~on_now[ai])[:, None, None, None]
        j_in = i_uses & occ_j & ~(apart & occ_i) & (is_open | ~on_now[aj])[:, None, None, None]
        joint = pred.probs[ai][:, :, None] * pred.probs[aj][:, None, :]  # [P, k, k]
        prob, step = _best(i_in | j_in, joint)
        for p in np.flatnonzero(prob >= cfg.min_probability):
            i, j = int(ai[p]), int(aj[p])
            p_i, p_j = (joint[p] * i_in[p].any(-1)).sum(), (joint[p] * j_in[p].any(-1)).sum()
            if abs(p_i - p_j) < 1e-9:
                entrant = i if _first_on(occ[i, :, r]) >= _first_on(occ[j, :, r]) else j  # both enter: the later one
            else:
                entrant = i if p_i > p_j else j
            if pred.speed_mps[entrant] < cfg.entrant_moving_mps:
                continue  # a holding entrant: not yet (see LiveConfig.entrant_moving_mps)
            s = int(step[p])
            xy = path[entrant, int(np.argmax(pred.probs[entrant])), s + 1]
            out.append(Candidate(INCURSION, keys[p][1], keys[p][2], float(prob[p]), s, xy))
    return out


def _first_on(occ: np.ndarray) -> int:
    """Earliest step any mode occupies the runway. Shapes: ``[k, T]`` -> int (T when never)."""
    steps = np.where(occ.any(-1), occ.argmax(-1), occ.shape[-1])
    return int(steps.min())


@dataclass
class Alert:
    """One alert episode (times in feed seconds)."""

    id: int
    kind: str
    agents: Tuple[int, int]
    runway: str
    first_t: int
    t: int
    prob: float
    t_conflict: int
    xy: np.ndarray
    first_t_conflict: int
    max_prob: float
    missing: int = 0
    closed_t: Optional[int] = None
    stage: str = CAUTION
    first_warning_t: Optional[int] = None
    history: List[Tuple[int, int, float, str]] = field(default_factory=list)  # (tick, conflict time, probability, stage)


class AlertTracker:
    """Merges per-tick candidates into episodes and reports their changes.

    Args:
        frame: the airport frame (lat/lon of conflict places).
        cfg: alert settings.
        emit: called with each JSON-ready record (``event``: open, update, close).
        warning_probability: joint probability from which a candidate without a stage of its own is a warning.
    """

    def __init__(self, frame: AirportFrame, cfg: LiveConfig, emit: Optional[Callable[[Mapping], None]] = None,
                 warning_probability: float = WARNING_PROBABILITY) -> None:
        self.frame, self.cfg, self.emit = frame, cfg, emit
        self.warning_probability = warning_probability
        self.open: Dict[Key, Alert] = {}
        self.closed: List[Alert] = []
        self._streak: Dict[Key, int] = {}  # consecutive ticks each conflict has been predicted
        self._next = 1

    def all(self) -> List[Alert]:
        return self.closed + list(self.open.values())

    def _record(self, event: str, a: Alert, t: int) -> None:
        if self.emit is None:
            return
        lat, lon = self.frame.metric_to_latlon(a.xy)
        self.emit({"event": event, "id": a.id, "kind": a.kind, "agents": list(a.agents), "runway": a.runway or None,
                   "t": int(t), "time": iso_time(t), "t_conflict": int(a.t_conflict), "lead_s": int(a.t_conflict - t),
                   "probability": round(a.prob, 3), "stage": a.stage, "lat": round(float(lat), 7), "lon": round(float(lon), 7),
                   "x_m": round(float(a.xy[0]), 1), "y_m": round(float(a.xy[1]), 1), "first_t": int(a.first_t)})

    def update(self, t: int, candidates: List[Candidate]) -> None:
        """Fold one tick's candidates in (open, update, close). A conflict opens an episode once it has been
        predicted at ``confirm_ticks`` consecutive ticks, and only while its conflict lies at most
        ``max_lead_s`` ahead."""
        seen = set()
        candidates = [c for c in candidates if c.step <= self.cfg.max_lead_s or c.key in self.open]
        streak = {c.key: self._streak.get(c.key, 0) + 1 for c in candidates}
        self._streak = streak
        for c in candidates:
            seen.add(c.key)
            a = self.open.get(c.key)
            tc = t + c.step
            if a is None and streak[c.key] < (c.confirm_ticks or self.cfg.confirm_ticks):
                continue
            stage = c.stage or (WARNING if c.prob >= self.warning_probability else CAUTION)
            if a is None:
                a = self.open[c.key] = Alert(self._next, c.kind, c.agents, c.runway, t, t, c.prob, tc, c.xy, tc, c.prob)
                self._next += 1
                self._escalate(a, stage, t)
                self._record("open", a, t)
            else:
                changed = abs(c.prob - a.prob) >= self.cfg.update_probability or abs(tc - a.t_conflict) >= self.cfg.update_time_s
                a.t, a.prob, a.t_conflict, a.xy, a.missing = t, c.prob, tc, c.xy, 0
                a.max_prob = max(a.max_prob, c.prob)
                if self._escalate(a, stage, t) or changed:
                    self._record("update", a, t)
            a.history.append((t, tc, c.prob, stage))
        for key in [k for k in self.open if k not in seen]:
            a = self.open[key]
            a.missing += 1
            if a.missing >= self.cfg.clear_ticks:
                self._close(key, t)

    @staticmethod
    def _escalate(a: Alert, stage: str, t: int) -> bool:
        """A caution episode becomes a warning at its first warning candidate; True when it did now."""
        if stage != WARNING or a.stage == WARNING:
            return False
        a.stage, a.first_warning_t = WARNING, t
        return True

    def _close(self, key: Key, t: int) -> None:
        a = self.open.pop(key)
        a.closed_t = t
        self.closed.append(a)
        self._record("close", a, t)

    def close_all(self, t: int) -> None:
        """Close every open episode (end of the feed or shutdown)."""
        for key in list(self.open):
            self._close(key, t)


class AlertEngine:
    """Both alert kinds on one predictor's ticks.

    Args:
        zones: the airport's runway zones.
        tracker: the episode tracker.
        cfg: alert settings.
        incursions: where the incursion candidates of a tick come from instead of the predicted modes
            (:func:`incursion_candidates`), e.g. the state logic's
            :meth:`~descent_pyg.live.state_logic.StateLogicEngine.candidates`; separation stays on the modes.
        separations: whether separation alerts are raised (False: incursions only, e.g. where the modes a tick
            carries are not the predictor's whose separation alerts they would be).
    """

    def __init__(self, zones: RunwayZones, tracker: AlertTracker, cfg: LiveConfig,
                 incursions: Optional[Callable[[TickPrediction], List[Candidate]]] = None,
                 separations: bool = True) -> None:
        self.zones, self.tracker, self.cfg, self.incursions = zones, tracker, cfg, incursions
        self.separations = separations
        self.last_t: Optional[int] = None

    def __call__(self, pred: TickPrediction) -> None:
        keys = set(self.tracker.open)
        runway = (self.incursions(pred) if self.incursions is not None
                  else incursion_candidates(pred, self.zones, self.cfg, keys))
        cands = (separation_candidates(pred, self.cfg, keys) if self.separations else []) + runway
        self.tracker.update(int(pred.t), cands)
        self.last_t = int(pred.t)

    def finish(self) -> None:
        if self.last_t is not None:
            self.tracker.close_all(self.last_t)

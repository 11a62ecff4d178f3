"""The state logic's incursion cautions confirmed by a predictor: a warning where the modes say the same conflict.

The state logic (:class:`~descent_pyg.live.state_logic.StateLogicEngine`) raises a caution as soon as an entrant's
state is unusual for the runway in use (it would need firm braking to stop at the holding position on its way, or
it leaves a hold towards the runway), and waits for a warning until the state leaves no doubt (it could no longer
stop at the strip edge with a normal taxi braking, or it has moved off a holding position). Between the two, the
entrant is either a compliant agent braking late or the errant one; a predictor that has learned how traffic moves
there tells them apart. Each caution of the state logic here carries the predictor's probability of the same
conflict (:func:`~descent_pyg.live.alerts.incursion_candidates` on its modes: pair and runway) and is a warning where
that probability reaches :data:`CONFIRMED_WARNING_PROBABILITY`; the state logic's own warnings stay warnings. A
caution opens an episode as a predicted conflict does, once raised at the tracker's ``confirm_ticks`` consecutive
ticks (the modes that may make it a warning flicker from tick to tick); the state logic's warnings open at their
first tick (:class:`~descent_pyg.live.state_logic.StateLogicConfig`).

The probability of a confirmed caution is at most :data:`CONFIRMED_CAP`, so a warning threshold of 1.0 gives the
state logic alone, and a threshold of 0 warns every caution: the operating curve of this entry runs between them.
"""

from __future__ import annotations

import dataclasses
from typing import Callable, List, Optional

from descent_pyg.live.alerts import CAUTION, WARNING, AlertTracker, Candidate, incursion_candidates
from descent_pyg.live.config import LiveConfig
from descent_pyg.live.predict import TickPrediction
from descent_pyg.live.state_logic import StateLogicEngine
from descent_pyg.live.zones import RunwayZones

CONFIRMED_CAP = 0.99
# The default operating point, chosen from the operating curves of docs/alerts.md ("Measured"): 0.3 false warnings per
# hour at KMDW and KSFO on their 10 compliant hours. 0.7 gave 0.6-0.7 there and a median reaction delay of 3.0 s at
# both (4.0 s at KSFO at 0.9), but 2.0 and 1.3 per hour on 3 fresh compliant hours (seed 201), against 1.0 and 0.7 at 0.9.
CONFIRMED_WARNING_PROBABILITY = 0.9
# The smallest predicted probability looked up: below every warning threshold of the operating curves (0.3 and up), so
# that each of them sees the probability it stages (the alert logic's own ``min_probability`` would cut at 0.5).
LOOKUP_MIN_PROBABILITY = 0.1


class ConfirmedStateLogic:
    """Incursion candidates of one tick: the state logic's, each caution with the predictor's probability.

    Args:
        logic: the state logic (only its :meth:`~descent_pyg.live.state_logic.StateLogicEngine.candidates` is called).
        zones: the airport's runway zones.
        cfg: alert settings (``min_probability`` is replaced by :data:`LOOKUP_MIN_PROBABILITY` for the lookup).
        tracker: the episode tracker the candidates go to (its open episodes continue a predicted conflict).
        warning_probability: the predicted probability from which a caution is a warning.
        modes: the predictor's prediction of a tick, given the tick's prediction that the state logic reads (same
            agents); called only at ticks holding a caution. ``None``: that prediction carries the modes itself.
    """

    def __init__(self, logic: StateLogicEngine, zones: RunwayZones, cfg: LiveConfig, tracker: AlertTracker,
                 warning_probability: float = CONFIRMED_WARNING_PROBABILITY,
                 modes: Optional[Callable[[TickPrediction], TickPrediction]] = None) -> None:
        self.logic, self.zones, self.tracker, self.warning_probability = logic, zones, tracker, warning_probability
        self.cfg = dataclasses.replace(cfg, min_probability=LOOKUP_MIN_PROBABILITY)
        self.modes = modes

    def __call__(self, pred: TickPrediction) -> List[Candidate]:
        """The candidates of ``pred``'s tick (shapes as :class:`~descent_pyg.live.predict.TickPrediction`; its
        modes are the predictor's unless ``modes`` gives them)."""
        cands = self.logic.candidates(pred)
        if not any(c.stage == CAUTION for c in cands):
            return cands
        predicted_pred = pred if self.modes is None else self.modes(pred)
        predicted = {c.key: c.prob for c in incursion_candidates(predicted_pred, self.zones, self.cfg,
                                                                 set(self.tracker.open))}
        out = []
        for c in cands:
            if c.stage == CAUTION:  # its warning comes from the modes: confirmed over ticks as theirs are
                prob = min(predicted.get(c.key, 0.0), CONFIRMED_CAP)
                c = dataclasses.replace(c, prob=prob, stage=WARNING if prob >= self.warning_probability else CAUTION,
                                        confirm_ticks=None)
            out.append(c)
        return out

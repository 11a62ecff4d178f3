"""Everything a live session needs, from a checkpoint alone (plus an optional data root)."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, Optional, Tuple

import torch

from descent_pyg.baselines.constant_velocity import ConstantVelocity
from descent_pyg.core.airports import Airport, get_airport, normalize_icao
from descent_pyg.core.config import Config
from descent_pyg.data.amelia_csv import airport_limits, altitude_bounds
from descent_pyg.live.config import LiveConfig
from descent_pyg.live.predict import Predictor, StaticMapModel, TickRunner
from descent_pyg.live.scenes import LiveScenes
from descent_pyg.live.state_logic import StateLogicEngine
from descent_pyg.live.tracks import TrackStore
from descent_pyg.maps.airfield import Airfield, load_airfield
from descent_pyg.training.evaluate import model_from_checkpoint

log = logging.getLogger(__name__)

CV_NAME = "constant_velocity"
MODEL_NAME = "descent"


@dataclass
class Runtime:
    """A loaded checkpoint with its airport's map, scene builder and altitude normalisation (``model``: the
    network serving the ticks, its map tokens encoded once, :class:`~descent_pyg.live.predict.StaticMapModel`)."""

    icao: str
    airport: Airport
    airfield: Airfield
    cfg: Config
    model: torch.nn.Module
    scenes: LiveScenes
    z_bounds: Tuple[float, float]
    live: LiveConfig

    def predictors(self, with_baseline: bool = False, model: bool = True) -> Dict[str, Predictor]:
        """``{"descent": model}`` and/or ``{"constant_velocity": baseline}``."""
        out: Dict[str, Predictor] = {MODEL_NAME: self.model} if model else {}
        if with_baseline:
            out[CV_NAME] = ConstantVelocity(self.cfg.scenes.fut_len)
        return out

    def runner(self, with_baseline: bool = False, model: bool = True) -> TickRunner:
        return TickRunner(self.scenes, self.predictors(with_baseline, model), self.z_bounds)

    def state_logic(self, zones: object, tracker: object, cfg: Optional[LiveConfig] = None) -> StateLogicEngine:
        """The airfield's state logic (:meth:`~descent_pyg.live.state_logic.StateLogicEngine.for_airfield`) on
        ``zones`` (its :class:`~descent_pyg.live.zones.RunwayZones`), feeding ``tracker`` (an
        :class:`~descent_pyg.live.alerts.AlertTracker`), with the alert settings ``cfg`` (default: the session's)."""
        return StateLogicEngine.for_airfield(self.airfield, zones, tracker, cfg or self.live, self.z_bounds[0])

    def store(self, smooth: bool = True) -> TrackStore:
        return TrackStore(self.airport, self.z_bounds, self.cfg.scenes.hist_len, self.live.silence_s, smooth,
                          self.live.stale_s)


def load_runtime(checkpoint: Path, airport: str, data_root: Optional[Path] = None,
                 live: Optional[LiveConfig] = None, threads: Optional[int] = None) -> Runtime:
    """Load the checkpoint (any architecture) and the airport's map.

    Args:
        checkpoint: a ``descent train`` checkpoint.
        airport: ICAO code.
        data_root: an Amelia root whose map and limits.json to use (as in training); ``None``: the
            shipped map and the registry ceiling.
        live: live settings (silence, alert thresholds).
        threads: torch intra-op threads (``None``: torch's default).
    """
    if threads is not None:
        torch.set_num_threads(int(threads))
    live = live or LiveConfig()
    icao = normalize_icao(airport)
    model, cfg = model_from_checkpoint(Path(checkpoint))
    af = load_airfield(icao, data_root=data_root, cfg=cfg.maps)
    model = StaticMapModel(model.eval(), af)
    limits = airport_limits(data_root, icao) if data_root is not None else None
    z = altitude_bounds(limits, icao)
    log.info("live %s: checkpoint %s, map %s, z bounds %s", icao, checkpoint, af.source, z)
    return Runtime(icao, get_airport(icao), af, cfg, model, LiveScenes(icao, af, cfg, live.context_agents), z, live)

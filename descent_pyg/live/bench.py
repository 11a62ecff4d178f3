"""``descent bench live``: per-tick latency of the live path (scene build, predictor, alerts) for N agents.

A tick's window comes from replaying a recorded (or freshly simulated) root's first CSV through the
live track store. When no second of it holds ``N`` tracked agents, agents of other seconds of the same
file are added, their ids offset so they are distinct agents (same movement statistics, other places
on the airfield); the result says how many seconds were pooled. Models are untrained builds of each
config (per-tick cost does not depend on the weights) unless a checkpoint is given.
"""

from __future__ import annotations

import logging
import tempfile
import time
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence

import numpy as np

from descent_pyg.core.airports import get_airport
from descent_pyg.core.config import Config
from descent_pyg.data.amelia_csv import airport_limits, altitude_bounds, list_track_files
from descent_pyg.live.alert_eval import head_csv
from descent_pyg.live.alerts import AlertEngine, AlertTracker
from descent_pyg.live.config import LiveConfig
from descent_pyg.live.loop import LiveLoop
from descent_pyg.live.predict import StaticMapModel, TickRunner
from descent_pyg.live.scenes import LiveScenes
from descent_pyg.live.source import LineSource
from descent_pyg.live.tracks import TrackStore, Window
from descent_pyg.live.web.bench_serve import ServedTicks
from descent_pyg.live.zones import RunwayZones
from descent_pyg.maps.airfield import load_airfield
from descent_pyg.sim.simulate import simulate
from descent_pyg.training.run import build_model

log = logging.getLogger(__name__)

ID_OFFSET = 10_000_000
TICK_S = 1.0  # the live loop predicts once per second of feed time


def recorded_windows(root: Path, icao: str, hist_len: int, seconds: int, every_s: int = 30) -> List[Window]:
    """Windows of every ``every_s``-th second of the first ``seconds`` of the root's first CSV (live track
    store, no model)."""
    store = TrackStore(get_airport(icao), altitude_bounds(airport_limits(root, icao), icao), hist_len, smooth=False)
    wins: List[Window] = []

    def keep(win: Window, preds: Dict) -> None:
        if win.t % every_s == 0 and win.num_agents:
            wins.append(win)

    path = list_track_files(root, icao)[0]
    with tempfile.TemporaryDirectory() as tmp:
        feed = head_csv(path, seconds, Path(tmp))
        LiveLoop(get_airport(icao), store, None, keep, fmt="csv", source_path=str(path)).run(LineSource(str(feed)))
    return wins


def pooled_window(wins: Sequence[Window], n: int, min_points: int) -> tuple:
    """A window of ``n`` focal-ready agents: the busiest second, then agents of the next busiest seconds.

    Returns:
        ``(window, seconds pooled)``; the window has ``min(n, available)`` agents.
    """
    def ready(w: Window) -> np.ndarray:
        return np.flatnonzero(w.present[:, -1] & (w.org.sum(1) >= min_points))

    order = sorted(wins, key=lambda w: -len(ready(w)))
    parts, have = [], 0
    for k, w in enumerate(order):
        rows = ready(w)[: n - have]
        parts.append((k, w, rows))
        have += len(rows)
        if have >= n:
            break
    ids = np.concatenate([w.agent_ids[r] + k * ID_OFFSET for k, w, r in parts])
    cat = (lambda attr: np.concatenate([getattr(w, attr)[r] for _, w, r in parts]))
    return Window(order[0].t, ids, cat("type_codes"), cat("seq"), cat("org"), cat("present")), len(parts)


def tick_latency(runner: TickRunner, engine: AlertEngine, win: Window, repeats: int,
                 served: Optional[Callable[[Window, object], None]] = None) -> Dict[str, float]:
    """Median and p95 wall time (s) of ``repeats`` ticks (scene build, prediction, alerts), after one warm-up.

    ``served``: also time each tick with the display publishing it (:class:`~descent_pyg.live.web.bench_serve.
    ServedTicks`), alternating with a plain tick so both see the same machine load; adds ``serve_*`` keys.
    """
    times: Dict[bool, List[float]] = {False: [], True: []}
    for r in range(repeats + 1):
        for serve in (False, True) if served is not None else (False,):
            t = time.perf_counter()
            for pred in runner.run(win).values():
                engine(pred)
                if serve:
                    served(win, pred)
            if r:
                times[serve].append(time.perf_counter() - t)
    out = {"tick_median_s": float(np.median(times[False])), "tick_p95_s": float(np.quantile(times[False], 0.95))}
    if served is not None:
        out.update(serve_tick_median_s=float(np.median(times[True])), serve_tick_p95_s=float(np.quantile(times[True], 0.95)))
        out["serve_ratio_median"] = out["serve_tick_median_s"] / out["tick_median_s"]
    return out


def bench_live(agents: Sequence[int], models: Dict[str, tuple], data_root: Optional[Path], airport: str,
               repeats: int = 10, window_s: int = 3600,
               context_agents: Sequence[int] = (LiveConfig.context_agents,), serve: bool = False) -> Dict[str, object]:
    """Per-tick latency per model and agent count.

    Args:
        agents: agent counts per tick.
        models: ``{label: (model, config)}``.
        data_root: a recorded root (``None``: simulate one hour at ``airport``).
        airport: ICAO code.
        repeats: timed ticks per cell.
        window_s: seconds of the first CSV the windows are drawn from.
        context_agents: most agents per scene, one row per value (0: every agent; see
            :class:`~descent_pyg.live.scenes.LiveScenes`).
        serve: also time every tick with the live display publishing it (``serve_*`` keys of each row).
    """
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(data_root) if data_root is not None else Path(tmp)
        if data_root is None:
            simulate([airport], hours=1, days=1, start_date="2023-06-01", seed=0, out_root=root)
        rows = []
        for label, (model, cfg) in models.items():
            model.eval()
            af = load_airfield(airport, data_root=root, cfg=cfg.maps)
            served = StaticMapModel(model, af)  # as a live session serves it (map tokens encoded once)
            z_bounds = altitude_bounds(airport_limits(root, airport), airport)
            zones, frame, n_params = RunwayZones.from_airfield(af), get_airport(airport).frame, model.num_parameters()
            wins = recorded_windows(root, airport, cfg.scenes.hist_len, window_s)
            for n in agents:
                win, pooled = pooled_window(wins, n, cfg.scenes.min_valid_points)
                for ctx in context_agents:
                    runner = TickRunner(LiveScenes(airport, af, cfg, ctx), {label: served}, z_bounds)
                    display = ServedTicks(af, LiveConfig(), airport) if serve else None
                    emit = display.alert_events.append if display is not None else None
                    engine = AlertEngine(zones, AlertTracker(frame, LiveConfig(), emit), LiveConfig())  # fresh episodes per cell
                    try:
                        res = tick_latency(runner, engine, win, repeats, display)
                    finally:
                        if display is not None:
                            display.close()
                    rows.append({"model": label, "agents": int(win.num_agents), "requested": int(n),
                                 "seconds_pooled": pooled, "context_agents": int(ctx), "parameters": n_params, **res,
                                 "ratio_to_tick_p95": res["tick_p95_s"] / TICK_S})
                    log.info("bench live %s: %s", label, rows[-1])
        busiest = max(len(w.agent_ids) for w in wins)
    return {"airport": airport, "busiest_second_agents": busiest, "repeats": repeats, "rows": rows}


def untrained(cfg: Config) -> tuple:
    """``(model, cfg)`` with random weights (latency does not depend on them)."""
    return build_model(cfg), cfg

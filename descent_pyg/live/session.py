"""A ``descent live`` session: feed -> loop -> prediction and alert JSON lines, closed cleanly on any exit."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Dict, List, Mapping, Optional

from descent_pyg.core.airports import get_airport, normalize_icao
from descent_pyg.core.errors import DescentInputError
from descent_pyg.data.amelia_csv import altitude_bounds
from descent_pyg.live.alerts import AlertEngine, AlertTracker
from descent_pyg.live.config import LiveConfig
from descent_pyg.live.confirmed_logic import ConfirmedStateLogic
from descent_pyg.live.loop import LiveLoop
from descent_pyg.live.output import JsonLinesWriter, prediction_records
from descent_pyg.live.runtime import CV_NAME, MODEL_NAME, load_runtime
from descent_pyg.live.source import LineSource
from descent_pyg.live.tracks import DEFAULT_SILENCE_S, TrackStore
from descent_pyg.live.web.display import open_display
from descent_pyg.live.zones import RunwayZones

log = logging.getLogger(__name__)

STATE_LOGIC_SOURCE, CONFIRMED_SOURCE, PREDICTOR_SOURCE = "state-logic", "confirmed", "predictor"
INCURSION_SOURCES = (CONFIRMED_SOURCE, STATE_LOGIC_SOURCE, PREDICTOR_SOURCE)


def _require_reports(loop: LiveLoop, feed: str, follow: bool) -> None:
    """A plain file that held no usable report is an input error (after the outputs are closed)."""
    if feed != "-" and not follow and loop.stats.accepted == 0:
        raise DescentInputError(f"no usable report in the feed ({loop.stats.summary()['bad']})", file=feed)


def run_session(checkpoint: Path, airport: str, feed: str, out: Optional[str], alerts: Optional[str], fmt: str = "auto",
                follow: bool = False, realtime: bool = False, data_root: Optional[Path] = None,
                live: Optional[LiveConfig] = None, threads: Optional[int] = None, csv_start: Optional[float] = None,
                predictor: str = MODEL_NAME, serve: Optional[str] = None,
                incursion_alerts: str = CONFIRMED_SOURCE) -> Dict[str, object]:
    """Run ``descent live`` until the feed ends or SIGINT / SIGTERM; returns the loop's summary.

    ``predictor``: ``descent`` (the checkpoint's network) or ``constant_velocity`` (the baseline on the same
    scenes). Stale agents are predicted (flagged) but take no part in the alerts. ``serve``: ``HOST:PORT`` of the
    live display (:mod:`descent_pyg.live.web`), called once per tick with the tick's window, prediction records and
    alert records; alerts are then computed even without ``alerts``. ``incursion_alerts``: runway-incursion alerts
    from the state logic with its cautions confirmed into warnings by the predictor's modes (``confirmed``, the
    default: :class:`~descent_pyg.live.confirmed_logic.ConfirmedStateLogic`, within 1 false warning per hour and
    earlier than the state logic alone on simulated traffic, docs/alerts.md), from the state logic alone
    (``state-logic``) or from the predictor's modes (``predictor``); separation alerts come from the predictor's
    modes either way.
    """
    if incursion_alerts not in INCURSION_SOURCES:
        raise DescentInputError(f"unknown incursion alert source {incursion_alerts!r}; one of {INCURSION_SOURCES}",
                                field="--incursion-alerts")
    rt = load_runtime(checkpoint, airport, data_root, live, threads)
    source = LineSource(feed, follow=follow)
    display = open_display(serve, rt.airfield, rt.live) if serve else None
    preds, alert_out = JsonLinesWriter(out), JsonLinesWriter(alerts)
    tick_alerts: List[Mapping] = []

    def emit(record: Mapping) -> None:
        alert_out.write(record)
        tick_alerts.append(record)

    engine = None
    if alerts or display:
        zones, tracker = RunwayZones.from_airfield(rt.airfield), AlertTracker(rt.airport.frame, rt.live, emit)
        logic = None
        if incursion_alerts != PREDICTOR_SOURCE:
            state = rt.state_logic(zones, tracker)
            logic = (state.candidates if incursion_alerts == STATE_LOGIC_SOURCE
                     else ConfirmedStateLogic(state, zones, rt.live, tracker))
        engine = AlertEngine(zones, tracker, rt.live, incursions=logic)
    store = rt.store()

    def on_tick(win: object, predictions: Dict[str, object]) -> None:
        pred = predictions[predictor]
        records = list(prediction_records(pred, rt.airport.frame, rt.icao, store.labels))
        for rec in records:
            preds.write(rec)
        if engine is not None:
            engine(pred.subset(~pred.stale))
        preds.flush()
        alert_out.flush()
        if display is not None:
            display(win, records, tick_alerts)
        tick_alerts.clear()

    runner = rt.runner(with_baseline=predictor == CV_NAME, model=predictor == MODEL_NAME)
    loop = LiveLoop(rt.airport, store, runner, on_tick, fmt=fmt, source_path=feed, realtime=realtime, live=rt.live,
                    csv_start=csv_start)
    try:
        summary = loop.run(source)
    finally:
        if engine is not None:
            engine.finish()
        preds.close()
        alert_out.close()
        if display is not None:
            display.close()
    summary.update(predictions=preds.count, alert_records=alert_out.count, stopped_by_signal=loop.stop)
    log.info("live: %s", summary)
    _require_reports(loop, feed, follow)
    return summary


def scan_feed(path: Path, airport: str, fmt: str = "auto", hist_len: int = 10,
              silence_s: float = DEFAULT_SILENCE_S) -> LiveLoop:
    """The feed reader and tracks without a model (what the fuzzer exercises); returns the finished loop.

    Raises:
        DescentInputError: the file held no usable report (naming the file).
    """
    ap = get_airport(normalize_icao(airport))
    store = TrackStore(ap, altitude_bounds(None, ap.icao), hist_len, silence_s)
    loop = LiveLoop(ap, store, None, None, fmt=fmt, source_path=str(path))
    loop.run(LineSource(str(path)))
    _require_reports(loop, str(path), False)
    return loop

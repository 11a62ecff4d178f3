"""The live loop: feed lines -> reports -> tracks -> one prediction tick per second of feed time.

Second ``T`` closes (and is predicted) once the feed's clock (:class:`~descent_pyg.live.clock.FeedClock`) has
passed ``T + 1 + lag_s``; a report of a closed second is ``late``, one far from the clock
``implausible_time`` (it never moves the clock), and each agent's own reports must come in time order
(``out_of_order`` / ``duplicate``). Bad lines are counted by kind and logged once per minute of feed time
(never raised), in the order of the lines, so each lands in the minute it was read in.

``--pace fast`` (replaying a recording) predicts every closed second as fast as it can. ``--pace realtime``
(a live feed: a growing file, standard input) runs the clock on the wall clock: a recording read in real
time is paced to its timestamps, and when a tick ran late only the newest closed second is predicted (the
skip is logged), so nothing queues. SIGINT / SIGTERM stop the ticks; the lines already read are still
counted, and the caller closes its outputs.
"""

from __future__ import annotations

import logging
import math
import signal
import time
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from descent_pyg.core.airports import Airport
from descent_pyg.live.clock import FeedClock
from descent_pyg.live.config import LiveConfig
from descent_pyg.live.feed import BadLine, CsvParser, FeedStats, Report, inside_fence
from descent_pyg.live.formats import make_parser
from descent_pyg.live.predict import TickPrediction, TickRunner
from descent_pyg.live.source import LineSource
from descent_pyg.live.tracks import TrackStore, Window

log = logging.getLogger(__name__)

OnTick = Callable[[Window, Dict[str, TickPrediction]], None]
WAIT_STEP_S = 0.05
Parsed = Tuple[Optional[Report], Optional[BadLine]]


class LiveLoop:
    """Runs the feed through tracks and predictors.

    Args:
        airport: the airport (fence, ceiling, frame).
        store: the track store.
        runner: builds the heterographs and runs the predictors.
        on_tick: called with each tick's window and predictions.
        fmt: ``auto``, ``csv``, ``traffic``, ``opensky`` or ``readsb`` (``adsb``: ``traffic``).
        source_path: the feed file (an Amelia file name gives the CSV's window start), or ``None``.
        realtime: run the clock on the wall clock (pace a recording, skip late ticks).
        batch_ticks: outside real-time mode, how many closed seconds are predicted in one batch (1: each at
            once). Each second's window is taken when it closes, so the batches change no input; a batch
            gives each tick the prediction it would get alone (:meth:`TickRunner.run_many`). ``on_tick`` runs
            when its batch does (at the latest at the end of each read chunk), so it must read only its window
            and predictions, not the store.
        handle_signals: stop gracefully on SIGINT / SIGTERM (after the current line) while running; ``False``
            leaves the caller's handling (a replay tool that ends as a whole).
        live: timing settings (``lag_s``, ``max_skew_s``, ``resync_reports``).
        csv_start: unix time of a CSV's Frame 0 (else from an Amelia file name, else 0).
        wall: the wall clock of real-time mode.
    """

    def __init__(self, airport: Airport, store: TrackStore, runner: Optional[TickRunner], on_tick: Optional[OnTick],
                 fmt: str = "auto", source_path: Optional[str] = None, realtime: bool = False,
                 live: Optional[LiveConfig] = None, csv_start: Optional[float] = None,
                 wall: Callable[[], float] = time.time, batch_ticks: int = 1, handle_signals: bool = True) -> None:
        if batch_ticks < 1:
            raise ValueError(f"batch_ticks must be >= 1, got {batch_ticks}")
        self.airport, self.store, self.runner, self.on_tick = airport, store, runner, on_tick
        self.batch_ticks = batch_ticks
        self.handle_signals = handle_signals
        self.fmt, self.realtime, self.csv_start = fmt, realtime, csv_start
        self.source_path = Path(source_path) if source_path not in (None, "-") else None
        cfg = live or LiveConfig()
        self.clock = FeedClock(cfg.lag_s, cfg.max_skew_s, cfg.resync_reports, wall if realtime else None)
        self.parser = None
        self.stats = FeedStats()
        self.first_sec: Optional[int] = None  # the oldest accepted second
        self.open_sec: Optional[int] = None  # every second before it is closed
        self.max_sec: Optional[int] = None  # the newest accepted second
        self.pending: List[int] = []
        self.queued: List[Tuple[Window, int, float]] = []  # (window, agents tracked, seconds to take it) to predict
        self.latencies: List[float] = []
        self.agents_per_tick: List[int] = []
        self.skipped = 0
        self.stop = False

    def _parse(self, text: str, line_no: int, truncated: bool) -> Parsed:
        """A line's report or why it is bad; ``(None, None)`` for a blank line or the header."""
        if not text.strip():
            return None, None
        self.stats.lines += 1
        if self.parser is None:
            self.parser = make_parser(self.fmt, text, self.airport, self.source_path, self.csv_start)
            self.store.smooth = not isinstance(self.parser, CsvParser)
        try:
            rep = self.parser.parse(text, line_no)
        except BadLine as bad:
            return None, BadLine("truncated", bad.detail) if truncated else bad
        if rep is None:
            self.stats.headers += 1
        return rep, None

    def handle_lines(self, lines: Sequence[Tuple[str, int, bool]]) -> None:
        """Parse a chunk of ``(text, line number, truncated)``, test the fence once, then take the lines in order."""
        parsed = [(self._parse(text, no, trunc), text, no) for text, no, trunc in lines]
        reports = [rep for (rep, _), _, _ in parsed if rep is not None]
        inside = iter(inside_fence(reports, self.airport))
        self._project([r for r in reports if r.xy_km is None])
        for (rep, bad), text, no in parsed:
            if bad is not None:
                self.stats.bad(bad.kind, no, text, bad.detail)
            elif rep is not None and not next(inside):
                self.stats.bad("outside_fence", no, text,
                               f"latitude/longitude {rep.lat:.5f}, {rep.lon:.5f} outside the {self.airport.icao} fence")
            elif rep is not None:
                self._offer(rep, text)
            if not self.stop:
                self.close_due()

    def _project(self, reports: List[Report]) -> None:
        """Airport-frame x/y of the reports without them (one vectorised call per chunk)."""
        if reports:
            x, y = self.airport.frame.latlon_to_xy_km(np.array([r.lat for r in reports]), np.array([r.lon for r in reports]))
            for r, xi, yi in zip(reports, x, y):
                r.xy_km = (float(xi), float(yi))

    def _offer(self, rep: Report, text: str) -> None:
        """Pass one report through the clock's plausibility test, then into the tracks."""
        if self.realtime and not self.stop:
            self._wait_for(rep.t)
        now, resyncs = self.clock.now(), self.clock.resyncs
        use, rejected = self.clock.offer(rep, text)
        self._reject(rejected, now)
        if self.clock.resyncs > resyncs and self.open_sec is not None and self.clock.now() < self.open_sec:
            log.warning("feed clock moved back: tracks restart")
            self.store.reset()
            self.first_sec = self.open_sec = self.max_sec = None
        for r, txt in use:
            self._ingest(r, txt)

    def _reject(self, held: Sequence[Tuple[Report, str]], now: Optional[float]) -> None:
        for r, txt in held:
            where = f"{r.t - now:+.0f} s from the feed clock" if now is not None else "no agreeing report"
            self.stats.bad("implausible_time", r.line, txt, f"time {r.t:.3f}: {where}")

    def _wait_for(self, t: float) -> None:
        """Real time: hold a report ahead of the clock (but plausible) until its time, ticking meanwhile."""
        while not self.stop:
            now = self.clock.now()
            if now is None or t <= now or t - now > self.clock.max_skew_s:
                return
            self.close_due()
            time.sleep(min(WAIT_STEP_S, t - now))

    def _ingest(self, rep: Report, text: str) -> None:
        """Add one plausible report to the tracks (``late`` when its second is closed)."""
        sec = int(math.floor(rep.t))
        if self.open_sec is not None and sec < self.open_sec:
            self.stats.bad("late", rep.line, text, f"time {rep.t:.3f}: second {sec} closed, the clock is past "
                           f"{self.open_sec - 1} + 1 + {self.clock.lag_s:g} s")
            return
        try:
            self.store.add(rep)
        except BadLine as bad:
            self.stats.bad(bad.kind, rep.line, text, bad.detail)
            return
        self.stats.accepted += 1
        self.clock.observe(rep.agent, rep.t)
        self.first_sec = sec if self.first_sec is None else min(self.first_sec, sec)
        self.max_sec = sec if self.max_sec is None else max(self.max_sec, sec)

    def close_due(self) -> None:
        """Close the seconds the clock has passed (plus the lag) and predict them."""
        last = self.clock.last_closed()
        if last is None or self.first_sec is None:
            return
        self._close_through(last)

    def _close_through(self, last: int) -> None:
        start = self.open_sec if self.open_sec is not None else self.first_sec
        if last < start:
            return
        self.pending.extend(range(start, last + 1))
        self.open_sec = last + 1
        self.run_pending()

    def run_pending(self) -> None:
        """Predict the closed seconds: all of them, or in real-time mode only the newest."""
        if not self.pending:
            return
        todo = self.pending[-1:] if self.realtime else self.pending
        if len(self.pending) > len(todo):
            self.skipped += len(self.pending) - len(todo)
            log.warning("tick late: skipped %d second(s), predicting the newest (t=%d)", len(self.pending) - 1, todo[-1])
        self.pending = []
        for t in todo:
            self.tick(t)

    def tick(self, t: int) -> None:
        """One prediction tick at second ``t`` (nothing to do while no agent is tracked).

        The window is taken now; its prediction waits in the queue until ``batch_ticks`` windows are there (or
        :meth:`flush`), so a batch's windows are exactly those one tick at a time would predict.
        """
        t0 = time.perf_counter()
        before = set(self.store.tracks)
        self.store.expire(t)
        self.clock.forget(before - set(self.store.tracks))
        self.stats.tick(float(t))
        if not self.store.tracks:
            return
        self.queued.append((self.store.window(t), len(self.store.tracks), time.perf_counter() - t0))
        if self.realtime or len(self.queued) >= self.batch_ticks:
            self.flush()

    def flush(self) -> None:
        """Predict the queued windows in one batch and hand each tick to ``on_tick``, in order.

        A tick's latency is its window's time plus its share of the batch's.
        """
        if not self.queued:
            return
        queued, self.queued = self.queued, []
        t0 = time.perf_counter()
        wins = [win for win, _, _ in queued]
        if self.runner is not None or self.on_tick is not None:
            preds = self.runner.run_many(wins) if self.runner is not None else [{} for _ in wins]
            if self.on_tick is not None:
                for win, pred in zip(wins, preds):
                    self.on_tick(win, pred)
        share = (time.perf_counter() - t0) / len(queued)
        self.latencies.extend(took + share for _, _, took in queued)
        self.agents_per_tick.extend(count for _, count, _ in queued)

    def run(self, source: LineSource) -> Dict[str, object]:
        """Consume ``source`` until its end or a stop signal; returns the summary."""
        previous = ({s: signal.signal(s, self._on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
                    if self.handle_signals else {})
        line_no = 0
        try:
            while not self.stop:
                lines = source.read()
                if lines is None:
                    break
                chunk = [(text, line_no + k + 1, source.unterminated and k == len(lines) - 1) for k, text in enumerate(lines)]
                line_no += len(lines)
                self.handle_lines(chunk)
                if not self.stop:
                    self.close_due()
                self.flush()
            tail = source.close()
            if tail is not None and tail.strip():
                self.stats.lines += 1
                self.stats.bad("truncated", line_no + 1, tail, "the last line has no end")
            self._finish()
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler)
            self.stats.flush()
        return self.summary()

    def _finish(self) -> None:
        """The held reports are taken or rejected; without a stop signal every open second is predicted."""
        now = self.clock.now()
        use, rejected = self.clock.finish()
        self._reject(rejected, now)
        for r, txt in use:
            self._ingest(r, txt)
        if not self.stop and self.max_sec is not None:
            self._close_through(self.max_sec)
        self.flush()

    def _on_signal(self, signum: int, frame: object) -> None:
        log.info("signal %d: stopping after the current line", signum)
        self.stop = True

    def summary(self) -> Dict[str, object]:
        """Lines, ticks and tick latency (``None`` without ticks: the summary is always valid JSON)."""
        lat = sorted(self.latencies)
        pct = (lambda q: lat[min(len(lat) - 1, int(q * len(lat)))] if lat else None)
        fmt = getattr(self.parser, "name", "csv" if isinstance(self.parser, CsvParser) else None)
        return {**self.stats.summary(), "format": fmt, "ticks": len(self.latencies), "skipped_ticks": self.skipped,
                "clock_resyncs": self.clock.resyncs, "dropped_silent": self.store.dropped_silent,
                "tick_median_s": pct(0.5), "tick_p95_s": pct(0.95)}

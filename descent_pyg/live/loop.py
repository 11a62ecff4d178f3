"""The live loop: feed lines -> reports -> tracks -> one prediction tick per second of feed time.

Second ``T`` is closed (and predicted) when the first report of a later second arrives, or at the end
of the input. Bad lines are counted by kind and logged once per minute of feed time (never raised).
In real-time mode (a growing file or stdin) the loop reads everything that is available before each
tick; when that closed several seconds (a tick ran late), only the newest is predicted and the skip is
logged, so nothing queues. Replaying a plain file predicts every second, as fast as it can run.
SIGINT / SIGTERM stop the loop after the current line or tick; the caller then closes its outputs.
"""

from __future__ import annotations

import logging
import math
import signal
import time
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence, Tuple

from descent_pyg.core.airports import Airport
from descent_pyg.live.feed import AdsbParser, BadLine, CsvParser, FeedStats, Report, detect_format, inside_fence
from descent_pyg.live.predict import TickPrediction, TickRunner
from descent_pyg.live.source import LineSource
from descent_pyg.live.tracks import TrackStore, Window

log = logging.getLogger(__name__)

OnTick = Callable[[Window, Dict[str, TickPrediction]], None]


class LiveLoop:
    """Runs the feed through tracks and predictors.

    Args:
        airport: the airport (fence, ceiling, frame).
        store: the track store.
        runner: builds the heterographs and runs the predictors.
        on_tick: called with each tick's window and predictions.
        fmt: ``auto``, ``csv`` or ``adsb``.
        source_path: the feed file (an Amelia file name gives the CSV's window start), or ``None``.
        realtime: skip to the newest closed second when ticks fall behind.
    """

    def __init__(self, airport: Airport, store: TrackStore, runner: Optional[TickRunner], on_tick: Optional[OnTick],
                 fmt: str = "auto", source_path: Optional[str] = None, realtime: bool = False) -> None:
        self.airport, self.store, self.runner, self.on_tick = airport, store, runner, on_tick
        self.fmt, self.realtime = fmt, realtime
        self.source_path = Path(source_path) if source_path not in (None, "-") else None
        self.parser = None
        self.stats = FeedStats()
        self.next_tick: Optional[int] = None
        self.pending: List[int] = []
        self.latencies: List[float] = []
        self.agents_per_tick: List[int] = []
        self.skipped = 0
        self.stop = False

    def _parser(self, text: str) -> object:
        fmt = detect_format(text) if self.fmt == "auto" else self.fmt
        self.store.smooth = fmt == "adsb"
        return AdsbParser(self.airport) if fmt == "adsb" else CsvParser(self.airport, self.source_path)

    def _parse(self, text: str, line_no: int, truncated: bool) -> Optional[Report]:
        """A line's report, or ``None`` (blank, header, or a bad line, then counted)."""
        if not text.strip():
            return None
        self.stats.lines += 1
        if self.parser is None:
            self.parser = self._parser(text)
        try:
            rep = self.parser.parse(text, line_no)
        except BadLine as bad:
            self.stats.bad("truncated" if truncated else bad.kind, line_no, text)
            return None
        if rep is None:
            self.stats.headers += 1
        return rep

    def handle_lines(self, lines: Sequence[Tuple[str, int, bool]]) -> None:
        """Parse a chunk of ``(text, line number, truncated)``, test the fence once, ingest in order."""
        parsed = [(self._parse(text, no, trunc), text) for text, no, trunc in lines]
        reports = [(rep, text) for rep, text in parsed if rep is not None]
        inside = inside_fence([rep for rep, _ in reports], self.airport)
        for (rep, text), ok in zip(reports, inside):
            if not ok:
                self.stats.bad("outside_fence", rep.line, text)
            else:
                self._ingest(rep, text)
            if self.stop:
                return

    def _ingest(self, rep: Report, text: str) -> None:
        """Add one report to the tracks; closes the seconds it completes (ticks run per mode)."""
        try:
            if self.next_tick is not None and rep.t < self.next_tick:
                raise BadLine("out_of_order", f"time {rep.t} before the open second {self.next_tick}")
            self.store.add(rep)
        except BadLine as bad:
            self.stats.bad(bad.kind, rep.line, text)
            return
        self.stats.accepted += 1
        sec = int(math.floor(rep.t))
        if self.next_tick is None:
            self.next_tick = sec
        elif sec > self.next_tick:
            gap_start = max(self.next_tick, sec - int(self.store.silence_s) - 1)
            self.pending.extend(range(gap_start, sec))
            self.next_tick = sec
            if not self.realtime:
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
        """One prediction tick at second ``t``."""
        t0 = time.perf_counter()
        self.store.expire(t)
        if self.runner is not None or self.on_tick is not None:
            win = self.store.window(t)
            preds = self.runner.run(win) if self.runner is not None else {}
            if self.on_tick is not None:
                self.on_tick(win, preds)
        self.latencies.append(time.perf_counter() - t0)
        self.agents_per_tick.append(len(self.store.tracks))
        self.stats.tick(float(t))

    def run(self, source: LineSource) -> Dict[str, object]:
        """Consume ``source`` until its end or a stop signal; returns the summary."""
        previous = {s: signal.signal(s, self._on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        line_no = 0
        try:
            while not self.stop:
                lines = source.read()
                if lines is None:
                    break
                chunk = [(text, line_no + k + 1, source.unterminated and k == len(lines) - 1) for k, text in enumerate(lines)]
                line_no += len(lines)
                self.handle_lines(chunk)
                self.run_pending()
            tail = source.close()
            if tail is not None and tail.strip():
                self.stats.lines += 1
                self.stats.bad("truncated", line_no + 1, tail)
            if not self.stop and self.next_tick is not None:
                self.pending.append(self.next_tick)
                self.run_pending()
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler)
            self.stats.flush()
        return self.summary()

    def _on_signal(self, signum: int, frame: object) -> None:
        log.info("signal %d: stopping after the current line", signum)
        self.stop = True

    def summary(self) -> Dict[str, object]:
        lat = sorted(self.latencies)
        pct = (lambda q: lat[min(len(lat) - 1, int(q * len(lat)))] if lat else float("nan"))
        return {**self.stats.summary(), "ticks": len(self.latencies), "skipped_ticks": self.skipped,
                "dropped_silent": self.store.dropped_silent, "tick_median_s": pct(0.5), "tick_p95_s": pct(0.95)}

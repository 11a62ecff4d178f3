"""The feed's clock: when a second may close (the watermark) and which report times are plausible.

Replaying (``--pace fast``), the clock is the lower median over the tracked agents of their newest report
time, so one agent whose clock runs ahead cannot move it; in real time (``--pace realtime``) it is the wall
clock shifted by the offset between the feed and the wall clock measured when the clock synchronised (0
for a live feed, the recording's time for a replayed one). A second ``T`` closes once the clock has passed
``T + 1 + lag_s``: reports of that second arriving up to ``lag_s`` after its end are kept.

A report more than ``max_skew_s`` from the clock is implausible. It is held back, and rejected
(``implausible_time``) when a plausible report follows it; it never moves the clock. Only when
``resync_reports`` implausible reports in a row agree with each other (within ``max_skew_s`` of their
median: the feed really jumped, e.g. after an outage) does the clock move to them, and they are kept. The
clock first synchronises on ``sync_reports`` agreeing reports (all of them at the end of a short feed), so a
bad first timestamp cannot set it.
"""

from __future__ import annotations

import logging
import math
import statistics
from typing import Callable, Dict, Iterable, List, Optional, Tuple

from descent_pyg.live.feed import Report

log = logging.getLogger(__name__)

DEFAULT_LAG_S = 1.5
DEFAULT_MAX_SKEW_S = 30.0
DEFAULT_RESYNC_REPORTS = 10
SYNC_REPORTS = 3

Held = Tuple[Report, str]


class FeedClock:
    """Watermark and time plausibility (module docstring).

    Args:
        lag_s: allowed lateness of a report after its second ends.
        max_skew_s: largest plausible distance of a report's time from the clock.
        resync_reports: agreeing implausible reports in a row that move the clock to them.
        wall: the wall clock (``time.time``) in real-time mode; ``None`` when replaying.
    """

    def __init__(self, lag_s: float = DEFAULT_LAG_S, max_skew_s: float = DEFAULT_MAX_SKEW_S,
                 resync_reports: int = DEFAULT_RESYNC_REPORTS, wall: Optional[Callable[[], float]] = None) -> None:
        if lag_s < 0 or max_skew_s <= 0 or resync_reports < 1:
            raise ValueError("lag_s must be >= 0, max_skew_s > 0 and resync_reports >= 1")
        self.lag_s, self.max_skew_s, self.resync_reports, self.wall = lag_s, max_skew_s, resync_reports, wall
        self.value: Optional[float] = None  # replay: the clock; real time: the offset feed - wall
        self.latest: Dict[int, float] = {}
        self.held: List[Held] = []
        self.resyncs = 0

    @property
    def synced(self) -> bool:
        return self.value is not None

    def now(self) -> Optional[float]:
        """The feed time now (``None`` before the clock synchronised)."""
        if self.value is None:
            return None
        return self.wall() + self.value if self.wall is not None else self.value

    def last_closed(self) -> Optional[int]:
        """The newest second that may close now: the clock is past its end plus the lag (``None`` before
        synchronisation)."""
        now = self.now()
        return None if now is None else math.floor(now - 1.0 - self.lag_s)

    def offer(self, rep: Report, text: str) -> Tuple[List[Held], List[Held]]:
        """``(reports to use now, in order; reports rejected as implausible)`` after one more report."""
        now = self.now()
        if now is not None and abs(rep.t - now) <= self.max_skew_s:
            rejected, self.held = self.held, []
            return [(rep, text)], rejected
        self.held.append((rep, text))
        need = SYNC_REPORTS if now is None else self.resync_reports
        return self._sync(need) if len(self.held) >= need else ([], [])

    def finish(self) -> Tuple[List[Held], List[Held]]:
        """At the end of the input: a clock never synchronised takes what agrees among the held reports."""
        if self.held and self.value is None:
            return self._sync(1)
        rejected, self.held = self.held, []
        return [], rejected

    def _sync(self, need: int) -> Tuple[List[Held], List[Held]]:
        mid = statistics.median_low([r.t for r, _ in self.held])
        agree = [h for h in self.held if abs(h[0].t - mid) <= self.max_skew_s]
        if len(agree) < need:
            return [], []
        rejected = [h for h in self.held if abs(h[0].t - mid) > self.max_skew_s]
        if self.value is not None:
            self.resyncs += 1
            log.warning("feed clock: %d reports in a row %.0f s from the clock agree; moving the clock to them",
                        len(agree), mid - self.now())
        self.held, self.latest = [], {}
        start = min(r.t for r, _ in agree)
        self.value = start - self.wall() if self.wall is not None else start
        return agree, rejected

    def observe(self, agent: int, t: float) -> None:
        """An accepted report of ``agent`` at ``t`` (moves a replay's clock)."""
        if t > self.latest.get(agent, -float("inf")):
            self.latest[agent] = t
        if self.wall is None and self.latest:
            self.value = max(self.value, statistics.median_low(self.latest.values()))

    def forget(self, agents: Iterable[int]) -> None:
        """Agents dropped from the tracks no longer hold the clock back."""
        for a in agents:
            self.latest.pop(a, None)

"""Runway locks: exclusive ownership plus a first-come-first-served timeline of reserved windows.

Every runway user books a window on the timeline: an arrival when it is spawned (its window covers
the last ``arrival_lock_lead_s`` before touchdown and the roll to the exit), a departure or a crossing
when it has stopped at its hold line (its window covers line-up, roll and lift-off, or the crossing).
A booking takes the earliest window free of every other booking on any of its locks, so arrivals and
departures alternate in booking order and neither stream can starve the other; ownership is still
exclusive, so an agent whose window has come waits until the previous user has actually left, and a
ground user that is late for its slot also waits while starting would cut into an arrival's window.
Windows are per lock and relative to the booking's start. A ground user (crossing, take-off) owns
every runway of its gate from the hold line, so it books each from its start until it has passed it
(and releases it there); a landing roll takes the runways it crosses only when it reaches them, so it
books those only around the intersection. Priority is marked per reservation (an arrival's later
taxi-in crossings are ordinary ground bookings). A ground user that is still waiting
well after its slot books afresh (:meth:`RunwayLocks.rebook`).
"""

from __future__ import annotations

from typing import Dict, FrozenSet, List, Optional, Set, Tuple

Windows = Dict[int, Tuple[float, float]]
Reservation = Tuple[float, float, int, FrozenSet[int]]


class RunwayLocks:
    """At most one owner per runway lock, plus the timeline of reserved ``[start, end)`` windows.

    Args:
        n_groups: number of lock groups of the airport.
    """

    def __init__(self, n_groups: int) -> None:
        self.owner: List[Optional[int]] = [None] * n_groups
        self.reservations: List[Reservation] = []  # (start, end, agent, locks)
        self.priority: Set[Reservation] = set()  # the reservations of airborne arrivals

    def is_free(self, groups: FrozenSet[int], agent: int) -> bool:
        """No other owner (reservations ignored: used by the reservation holder itself)."""
        return all(self.owner[g] in (None, agent) for g in groups)

    def acquire(self, groups: FrozenSet[int], agent: int) -> None:
        for g in groups:
            self.owner[g] = agent

    def release(self, groups: FrozenSet[int], agent: int, t: float) -> None:
        """Release ownership of ``groups`` and drop the agent's reservations on them that started already."""
        for g in groups:
            if self.owner[g] == agent:
                self.owner[g] = None
        self.reservations = [r for r in self.reservations if not (r[2] == agent and r[0] <= t and r[3] <= groups)]

    def earliest_slot(self, groups: FrozenSet[int], t: float, duration: float) -> float:
        """Earliest start ``>= t`` of a window of ``duration`` free of other reservations on ``groups``."""
        return self.earliest_window({g: (0.0, duration) for g in groups}, t)

    def earliest_window(self, windows: Windows, t: float) -> float:
        """Earliest start ``>= t`` such that each lock ``g`` is free of reservations on ``[start + a, start + b)``.

        ``windows`` maps lock -> ``(a, b)`` seconds relative to the start.
        """
        start, moved = t, True
        while moved:
            moved = False
            for s, e, _, g in self.reservations:
                for k in g:
                    if k in windows and s < start + windows[k][1] and e > start + windows[k][0]:
                        # Only strictly later starts count: (e - a) + a can round below e, which would
                        # otherwise re-trigger the same reservation forever.
                        later = e - windows[k][0]
                        if later > start:
                            start, moved = later, True
        return start

    def window_free(self, windows: Windows, agent: int, t: float, slack: float = 0.0) -> bool:
        """No arrival's (priority) reservation overlaps the windows started at ``t`` by more than ``slack`` s."""
        for r in self.reservations:
            s, e, a, g = r
            if a != agent and r in self.priority and any(k in windows and s + slack < t + windows[k][1] and e > t + windows[k][0] for k in g):
                return False
        return True

    def book(self, windows: Windows, agent: int, t: float) -> float:
        """Reserve the earliest start ``>= t`` of per-lock windows (see :meth:`earliest_window`); returns it."""
        start = self.earliest_window(windows, t)
        self.reserve_windows(windows, agent, start)
        return start

    def reserve_windows(self, windows: Windows, agent: int, start: float, priority: bool = False) -> None:
        """Reserve ``[start + a, start + b)`` on each lock ``g`` with ``windows[g] = (a, b)``.

        ``priority`` marks an airborne arrival, which cannot wait: a ground user that is late for its
        slot waits while starting would overlap such a window (:meth:`window_free`).
        """
        for g, (a, b) in sorted(windows.items()):
            self.reserve(frozenset({g}), agent, start + a, start + b, priority)

    def reserve(self, groups: FrozenSet[int], agent: int, start: float, end: float, priority: bool = False) -> None:
        res = (start, end, agent, groups)
        self.reservations.append(res)
        if priority:
            self.priority.add(res)

    def rebook(self, windows: Windows, agent: int, t: float) -> float:
        """Drop the agent's reservations on the locks of ``windows`` and book them afresh from ``t``; returns the start.

        A ground user whose slot passed while it could not start (the previous user overran) would
        otherwise wait for a gap between arrivals booked after it; a fresh booking keeps it first in line.
        """
        keys = frozenset(windows)
        self.reservations = [r for r in self.reservations if not (r[2] == agent and r[3] <= keys)]
        return self.book(windows, agent, t)

    def drop_past(self, t: float, horizon: float = 600.0) -> None:
        """Forget reservations that ended more than ``horizon`` seconds ago."""
        self.reservations = [r for r in self.reservations if r[1] > t - horizon]
        self.priority = {r for r in self.priority if r[1] > t - horizon}

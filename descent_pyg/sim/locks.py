"""Runway locks: exclusive ownership plus a first-come-first-served timeline of reserved windows.

Every runway user books a window on the timeline: an arrival when it is spawned (its window covers
the last ``arrival_lock_lead_s`` before touchdown and the roll to the exit), a departure or a crossing
when it has stopped at its hold line (its window covers line-up, roll and lift-off, or the crossing).
A booking takes the earliest window free of every other booking on any of its locks, so arrivals and
departures alternate in booking order and neither stream can starve the other; ownership is still
exclusive, so an agent whose window has come waits until the previous user has actually left, and a
ground user that is late for its slot also waits while starting would cut into an arrival's window.
Windows are per lock and relative to the booking's start: a crossing or a roll books each runway from
shortly before it is predicted to enter it until it has passed it (and releases it there), so a roll
through an intersection blocks the crossed runway only around the intersection.
"""

from __future__ import annotations

from typing import Dict, FrozenSet, List, Optional, Set, Tuple

Windows = Dict[int, Tuple[float, float]]


class RunwayLocks:
    """At most one owner per runway lock, plus the timeline of reserved ``[start, end)`` windows.

    Args:
        n_groups: number of lock groups of the airport.
    """

    def __init__(self, n_groups: int) -> None:
        self.owner: List[Optional[int]] = [None] * n_groups
        self.reservations: List[Tuple[float, float, int, FrozenSet[int]]] = []
        self.priority: Set[int] = set()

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
        for s, e, a, g in self.reservations:
            if a != agent and a in self.priority and any(k in windows and s + slack < t + windows[k][1] and e > t + windows[k][0] for k in g):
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
        if priority:
            self.priority.add(agent)
        for g, (a, b) in sorted(windows.items()):
            self.reserve(frozenset({g}), agent, start + a, start + b)

    def reserve(self, groups: FrozenSet[int], agent: int, start: float, end: float) -> None:
        self.reservations.append((start, end, agent, groups))

    def drop_past(self, t: float, horizon: float = 600.0) -> None:
        """Forget reservations that ended more than ``horizon`` seconds ago."""
        self.reservations = [r for r in self.reservations if r[1] > t - horizon]

"""Runway locks: exclusive ownership plus a first-come-first-served timeline of reserved windows.

Every runway user books a window on the timeline: an arrival when it is spawned (its window covers
the last ``arrival_lock_lead_s`` before touchdown and the roll to the exit), a departure or a crossing
when it has stopped at its hold line (its window covers line-up, roll and lift-off, or the crossing).
A booking takes the earliest window free of every other booking on any of its locks, so arrivals and
departures alternate in booking order and neither stream can starve the other; ownership is still
exclusive, so an agent whose window has come waits until the previous user has actually left.
Windows are per lock: a roll that only crosses another runway books (and holds) that runway only until
it has passed the intersection.
"""

from __future__ import annotations

from typing import Dict, FrozenSet, List, Optional, Tuple


class RunwayLocks:
    """At most one owner per lock group; arrivals reserve ``[start, end)`` windows ahead of time.

    Args:
        n_groups: number of lock groups of the airport.
    """

    def __init__(self, n_groups: int) -> None:
        self.owner: List[Optional[int]] = [None] * n_groups
        self.reservations: List[Tuple[float, float, int, FrozenSet[int]]] = []

    def _reserved_by_other(self, groups: FrozenSet[int], agent: int, start: float, end: float) -> bool:
        return any(a != agent and g & groups and s < end and e > start for s, e, a, g in self.reservations)

    def can_acquire(self, groups: FrozenSet[int], agent: int, t: float, duration: float) -> bool:
        """Free now, and no other agent's reservation starts within ``duration`` seconds."""
        return all(self.owner[g] in (None, agent) for g in groups) and not self._reserved_by_other(groups, agent, t, t + duration)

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
        return self.earliest_window({g: duration for g in groups}, t)

    def earliest_window(self, windows: Dict[int, float], t: float) -> float:
        """Earliest start ``>= t`` such that each lock ``g`` is free of reservations for ``windows[g]`` seconds."""
        start, moved = t, True
        while moved:
            moved = False
            for s, e, _, g in self.reservations:
                if e > start and any(s < start + windows[k] for k in g if k in windows):
                    start, moved = e, True
        return start

    def book(self, windows: Dict[int, float], agent: int, t: float) -> float:
        """Reserve the earliest start ``>= t`` of per-lock windows ``{lock: seconds}``; returns the start."""
        start = self.earliest_window(windows, t)
        self.reserve_windows(windows, agent, start)
        return start

    def reserve_windows(self, windows: Dict[int, float], agent: int, start: float) -> None:
        """Reserve ``[start, start + windows[g])`` on each lock ``g``."""
        for g, dur in sorted(windows.items()):
            self.reserve(frozenset({g}), agent, start, start + dur)

    def reserve(self, groups: FrozenSet[int], agent: int, start: float, end: float) -> None:
        self.reservations.append((start, end, agent, groups))

    def drop_past(self, t: float, horizon: float = 600.0) -> None:
        """Forget reservations that ended more than ``horizon`` seconds ago."""
        self.reservations = [r for r in self.reservations if r[1] > t - horizon]

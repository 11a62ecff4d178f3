"""Runway lock groups: exclusive ownership plus arrival reservations (time windows)."""

from __future__ import annotations

from typing import FrozenSet, List, Optional, Tuple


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
        """Release ownership and drop the agent's reservations that started already."""
        for g in groups:
            if self.owner[g] == agent:
                self.owner[g] = None
        self.reservations = [r for r in self.reservations if not (r[2] == agent and r[0] <= t)]

    def earliest_slot(self, groups: FrozenSet[int], t: float, duration: float) -> float:
        """Earliest start ``>= t`` of a window of ``duration`` free of other reservations on ``groups``."""
        start, moved = t, True
        while moved:
            moved = False
            for s, e, _, g in self.reservations:
                if g & groups and s < start + duration and e > start:
                    start, moved = e, True
        return start

    def reserve(self, groups: FrozenSet[int], agent: int, start: float, end: float) -> None:
        self.reservations.append((start, end, agent, groups))

    def drop_past(self, t: float, horizon: float = 600.0) -> None:
        """Forget reservations that ended more than ``horizon`` seconds ago."""
        self.reservations = [r for r in self.reservations if r[1] > t - horizon]

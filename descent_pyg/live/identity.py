"""Agent identity of ADS-B reports: the icao24 address, split by callsign where two aircraft share one.

An address normally names one aircraft, and its agent id is ``int(icao24, 16)``. A report whose callsign
differs from every callsign already seen on its address (a duplicated or mis-set transponder address) is
another agent, with id ``int(icao24, 16) + k * 2**24`` (``k`` the smallest index not in use on that address).
A report without a callsign goes to the address's agent nearest to it (most reports carry no callsign:
readsb and OpenSky give it only with the identification message); the first callsign reported on an
address that had none binds to that agent. Amelia CSV rows keep their ``ID``.
"""

from __future__ import annotations

from typing import Callable, Dict, List, Tuple

import numpy as np

from descent_pyg.live.feed import Report

ADDRESS_SPAN = 1 << 24  # ids above this are the second, third ... aircraft on one address


class Identities:
    """Maps ``(icao24, callsign)`` to agent ids and keeps each agent's labels.

    Args:
        distance: ``(agent id, position [2] m) -> m``, the distance of a report from an agent's track.
    """

    def __init__(self, distance: Callable[[int, np.ndarray], float]) -> None:
        self.distance = distance
        self.on_address: Dict[str, List[int]] = {}
        self.labels: Dict[int, Tuple[str, str]] = {}  # id -> (icao24, callsign)

    def resolve(self, rep: Report, pos: np.ndarray) -> int:
        """The agent id of ``rep`` (at ``pos [2]`` m), creating the agent when it is new."""
        if not rep.icao24:
            self.labels.setdefault(rep.agent, ("", ""))
            return rep.agent
        ids = self.on_address.setdefault(rep.icao24, [])
        cs = rep.callsign
        if cs:
            for a in ids:
                if self.labels[a][1] == cs:
                    return a
            for a in ids:
                if not self.labels[a][1]:
                    self.labels[a] = (rep.icao24, cs)
                    return a
        elif ids:
            return min(ids, key=lambda a: self.distance(a, pos))
        used = {(a - int(rep.icao24, 16)) // ADDRESS_SPAN for a in ids}
        k = next(i for i in range(len(ids) + 1) if i not in used)
        agent = int(rep.icao24, 16) + k * ADDRESS_SPAN
        ids.append(agent)
        self.labels[agent] = (rep.icao24, cs)
        return agent

    def forget(self, agent: int) -> None:
        """Drop a silent agent (its id may be given again)."""
        icao, _ = self.labels.pop(agent, ("", ""))
        if icao and agent in self.on_address.get(icao, []):
            self.on_address[icao].remove(agent)

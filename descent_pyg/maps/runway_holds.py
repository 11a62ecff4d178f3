"""Runway holding positions: the map's hold-line nodes, each assigned to the runway it protects.

A taxiing aircraft or vehicle that must not enter a runway stops at the holding position of its taxiway. The
simulator stops it at the last hold-line node of its path before the runway (:func:`descent_pyg.sim.routes.build_gates`),
or, where its path has none in reach, 40 m before the runway stretch: in the first compliant simulated hour of
docs/alerts.md, 75 % (KMDW) and 84 % (KSFO) of the agents that stood within 150 m of a strip stood within 10 m of a
hold-line node of it, the others (queues, stands, the fallback) farther away. So the distance to the holding position ahead says earlier than the
distance to the strip edge whether an agent can still stop there, and an agent that stood at one and moves towards
the runway has left it. Each hold-line node is assigned to the nearest runway whose paved strip it lies beside,
within ``reach_m`` of the strip edge, and keeps the side of that runway it lies on.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np

from descent_pyg.maps.runway_zones import RunwayZones


def runway_frame(points: np.ndarray, origin: np.ndarray, axis: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Arc position, distance from the centreline and side (+1 left of the axis, -1 right) of each point for each
    runway axis. Shapes: ``points [N, 2]``, ``origin [R, 2]``, ``axis [R, 2]`` unit vectors -> three ``[N, R]``."""
    rel = points[:, None, :] - origin[None]  # [N, R, 2]
    along = (rel * axis[None]).sum(-1)
    signed = axis[None, :, 0] * rel[..., 1] - axis[None, :, 1] * rel[..., 0]
    return along, np.abs(signed), np.where(signed >= 0.0, 1.0, -1.0)


@dataclass(frozen=True)
class RunwayHolds:
    """Holding positions per runway. Shapes: ``xy [H, 2]`` (m), ``runway [H]`` index into the zones,
    ``cross [H]`` m from that runway's centreline, ``side [H]`` +1 / -1 (:func:`runway_frame`); ``origin [R, 2]``
    and ``axis [R, 2]``: the runways' axes (:class:`~descent_pyg.maps.runway_zones.RunwayZones`)."""

    xy: np.ndarray
    runway: np.ndarray
    cross: np.ndarray
    side: np.ndarray
    origin: np.ndarray
    axis: np.ndarray

    @classmethod
    def from_points(cls, points: np.ndarray, zones: RunwayZones, half_width_m: float, reach_m: float) -> "RunwayHolds":
        """Assign hold-line nodes ``points [H, 2]`` to the nearest runway whose strip (``half_width_m`` of the
        centreline, beside its paved length) they lie within ``reach_m`` of; the others are dropped (a hold line
        far from every runway protects none of them)."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        origin, axis = np.asarray(zones.origin, dtype=np.float64).reshape(-1, 2), np.asarray(zones.axis, dtype=np.float64).reshape(-1, 2)
        if len(pts) == 0 or len(zones) == 0:
            return cls(np.zeros((0, 2)), np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0), origin, axis)
        along, cross, side = runway_frame(pts, origin, axis)  # [H, R] each
        beside = (along >= zones.paved[None, :, 0] - half_width_m) & (along <= zones.paved[None, :, 1] + half_width_m)
        reach = beside & (cross > half_width_m) & (cross <= half_width_m + reach_m)
        dist = np.where(reach, cross, np.inf)
        r = np.argmin(dist, axis=1)  # [H]
        k = np.flatnonzero(np.isfinite(dist[np.arange(len(pts)), r]))
        return cls(pts[k], r[k].astype(np.int64), cross[k, r[k]], side[k, r[k]], origin, axis)

    def __len__(self) -> int:
        return len(self.runway)

    def _along_way(self, r: int, pos: np.ndarray, vel: np.ndarray, corridor_m: float) -> Optional[tuple]:
        """Runway ``r``'s holding positions on the side of the centreline of an agent at ``pos [2]`` moving with
        ``vel [2]`` (m/s), within ``corridor_m`` of the line along its velocity: ``(rows, ahead_m, cross_m)``, their
        indices, distances ahead of the agent along the velocity (negative behind it) and its own distance from the
        centreline; ``None`` where the agent does not move or the runway has none."""
        pos, vel = np.asarray(pos, dtype=np.float64), np.asarray(vel, dtype=np.float64)
        speed = float(np.hypot(vel[0], vel[1]))
        sel = np.flatnonzero(self.runway == r)
        if speed <= 0.0 or len(sel) == 0:
            return None
        _, cross, side = runway_frame(pos[None], self.origin[r : r + 1], self.axis[r : r + 1])
        u = vel / speed
        rel = self.xy[sel] - pos  # [h, 2]
        lateral = np.abs(rel[:, 0] * u[1] - rel[:, 1] * u[0])
        keep = (self.side[sel] == side[0, 0]) & (lateral <= corridor_m)
        return sel[keep], (rel @ u)[keep], float(cross[0, 0])

    def on_way(self, r: int, pos: np.ndarray, vel: np.ndarray, corridor_m: float) -> Optional[Tuple[float, float]]:
        """The holding position of runway ``r`` on the way of an agent at ``pos [2]`` moving with ``vel [2]`` (m/s).

        Candidates are ``r``'s hold lines on the agent's side of the centreline, ahead of it and within
        ``corridor_m`` of the line along its velocity; of these, the one nearest the runway (a taxiway may hold an
        outer hold line too, where the simulator does not stop). Returns ``(ahead_m, cross_m)``: its distance ahead
        of the agent along the velocity and its distance from the centreline; ``None`` where there is none or the
        agent does not move.
        """
        way = self._along_way(r, pos, vel, corridor_m)
        if way is None or not (way[1] >= 0.0).any():
            return None
        rows, ahead = way[0][way[1] >= 0.0], way[1][way[1] >= 0.0]
        best = int(np.argmin(self.cross[rows]))
        return float(ahead[best]), float(self.cross[rows[best]])

    def passed(self, r: int, pos: np.ndarray, vel: np.ndarray, corridor_m: float, within_m: float) -> bool:
        """Has an agent at ``pos [2]`` moving with ``vel [2]`` (m/s) passed a holding position of runway ``r`` in the
        last ``within_m`` metres: one on its side of the centreline and farther from it than the agent, behind it
        along its velocity by at most ``within_m``, within ``corridor_m`` of the line along its velocity?"""
        way = self._along_way(r, pos, vel, corridor_m)
        if way is None:
            return False
        rows, ahead, cross = way
        return bool(((self.cross[rows] > cross) & (ahead < 0.0) & (ahead >= -within_m)).any())

    def nearest(self, r: int, pos: np.ndarray) -> float:
        """Distance (m) from ``pos [2]`` to runway ``r``'s nearest holding position on its side (inf where none)."""
        pos = np.asarray(pos, dtype=np.float64)
        sel = np.flatnonzero(self.runway == r)
        if len(sel) == 0:
            return float("inf")
        side = runway_frame(pos[None], self.origin[r : r + 1], self.axis[r : r + 1])[2][0, 0]
        sel = sel[self.side[sel] == side]
        return float(np.hypot(*(self.xy[sel] - pos).T).min()) if len(sel) else float("inf")

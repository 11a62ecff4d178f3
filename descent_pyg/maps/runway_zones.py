"""Runway zones of an airfield: where a runway is occupied and when it is in use, from positions alone.

The runway lines of the map include AmeliaMaps' ``EXTENSION_M`` (1609 m) extensions past both ends; the paved
runway is the middle part (:func:`paved_extent`, the simulator's rule as well). A runway is *occupied*
(:func:`occupancy`) by a point inside its paved strip (``runway_half_width_m`` of the centreline) or on short
final (within ``final_zone_m`` of a paved end on the extended centreline, moving towards the runway faster than
``final_min_speed_mps``). It is *in use* (:func:`runway_use`) by an agent that occupies it, and by one on a
runway crossing it that will run through the intersection: a take-off (lined up, or rolling and gaining speed)
uses the whole crossed runway until it has passed the intersection, a landing (rolling and not gaining speed:
on final or slowing down) only the crossed runway's stretch inside its own runway's holding positions
(:data:`CROSSING_ZONE_M` of its centreline, :func:`crossing_stretch`). These are the simulator's runway locks
(:mod:`descent_pyg.sim.locks`): a take-off owns every runway its roll crosses from its hold line until it has passed
it, and a landing takes the runways it crosses only when it reaches them, so that traffic may cross them elsewhere
while it is still short of them.

One geometry serves the simulator's runway locks (:mod:`descent_pyg.sim.world` takes its paved extent from here),
the live alerts and the true events (:mod:`descent_pyg.live.zones`, with the settings of ``LiveConfig``); it
depends on the map alone, so lower layers can use it too.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import List, Tuple

import numpy as np

from descent_pyg.maps.airfield import Airfield

EXTENSION_M = 1609.0  # AmeliaMaps extends each runway line by this much past both paved ends
MIN_PAVED_M = 300.0  # a runway line shorter than this plus both extensions is taken as paved over its middle half


def paved_extent(length_m: float) -> Tuple[float, float]:
    """Arc positions (m from the line's first end) of the paved runway's two ends on a runway line of ``length_m``."""
    ext = EXTENSION_M if length_m - 2 * EXTENSION_M >= MIN_PAVED_M else 0.25 * length_m
    return ext, length_m - ext


@dataclass(frozen=True)
class ZoneGeometry:
    """How wide a runway's strip and its final-approach zone are (m, m/s); the defaults of ``LiveConfig``."""

    runway_half_width_m: float = 30.0
    final_zone_m: float = 900.0
    final_half_width_m: float = 60.0
    final_min_speed_mps: float = 20.0


@dataclass
class RunwayZones:
    """Runway axes. Shapes: ``origin [R, 2]``, ``axis [R, 2]`` unit vectors, ``paved [R, 2]`` arc positions.

    ``cross_at [R, R]`` (derived): arc position along runway ``i`` of the point where runway ``j``'s paved
    centreline crosses or comes within ``TOUCH_M`` of runway ``i``'s, NaN where they do not meet (and on
    the diagonal). ``cross_span [R, R]`` (derived): half the length of runway ``i``'s stretch within
    :data:`CROSSING_ZONE_M` of runway ``j``'s centreline (``CROSSING_ZONE_M / sin`` of their angle, the angle taken
    as at least ``MIN_CROSSING_DEG``), NaN where they do not meet.
    """

    names: List[str]
    origin: np.ndarray
    axis: np.ndarray
    paved: np.ndarray
    cross_at: np.ndarray = field(init=False, repr=False)
    cross_span: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        n = len(self.names)
        self.cross_at = np.full((n, n), np.nan)
        for i in range(n):
            for j in range(n):
                if i != j:
                    self.cross_at[i, j] = self.paved[i, 0] + _meeting_arc(self._paved_ends(i), self._paved_ends(j))
        sine = np.abs(self.axis[:, None, 0] * self.axis[None, :, 1] - self.axis[:, None, 1] * self.axis[None, :, 0])
        sine = np.maximum(sine, np.sin(np.radians(MIN_CROSSING_DEG)))  # [R, R]
        self.cross_span = np.where(np.isfinite(self.cross_at), CROSSING_ZONE_M / sine, np.nan)

    def _paved_ends(self, i: int) -> Tuple[np.ndarray, np.ndarray]:
        return self.origin[i] + self.axis[i] * self.paved[i, 0], self.origin[i] + self.axis[i] * self.paved[i, 1]

    @classmethod
    def from_airfield(cls, af: Airfield) -> "RunwayZones":
        names, origin, axis, paved = [], [], [], []
        for rw in af.runways:
            a, b = np.asarray(rw.end_a, dtype=np.float64), np.asarray(rw.end_b, dtype=np.float64)
            length = float(np.linalg.norm(b - a))
            names.append(rw.name)
            origin.append(a)
            axis.append((b - a) / max(length, 1e-9))
            paved.append(paved_extent(length))
        return cls(names, np.array(origin).reshape(-1, 2), np.array(axis).reshape(-1, 2), np.array(paved).reshape(-1, 2))

    def __len__(self) -> int:
        return len(self.names)


# Paved centrelines that end within this distance of each other meet (a runway end on another's edge).
TOUCH_M = 60.0
# Slower than this (its whole speed, not only along the runway: a crossing at right angles moves across it), an
# agent stands and has no direction of travel: lined up, it may still roll either way.
STANDING_MPS = 1.0
# Faster than this along its runway, an agent rolls (a take-off or a landing): above every taxi speed (the
# simulator's taxi straights are 9-15 m/s, airlines' taxi limit is about 30 kt), so a taxi crossing or a
# back-taxi of a runway does not put the runways crossing it in use.
ROLLING_MPS = 18.0
# A landing on runway j uses a runway i that it crosses within this distance of j's centreline: between j's runway
# holding positions, 250 ft from the centreline for the approach category C/D runways of these airports (FAA AC
# 150/5300-13B, runway to holding position separation). The simulator lets traffic cross runway i elsewhere while a
# landing on j is still short of i (the landing books i only from a few seconds before it reaches it), and the
# recorded future warned of every such crossing, 150-500 m from the intersection, while the whole of runway i
# counted as in use.
CROSSING_ZONE_M = 76.0
# Gaining speed faster than this (m/s per s) along its runway, a roll is a take-off (the simulator's take-off rolls
# accelerate at 1.8-2.4 m/s²); a landing holds its approach speed on final and slows down after touchdown.
TAKEOFF_ACCEL_MPS2 = 0.5
# runway_use's ``via`` codes: no use, use of the crossed runway's stretch at the intersection, use of all of it.
VIA_NONE, VIA_INTERSECTION, VIA_RUNWAY = 0, 1, 2
# Runways that meet at a shallower angle than this (a runway end touching another's edge) are taken as meeting at
# it, so that the stretch of runway i within CROSSING_ZONE_M of j stays short.
MIN_CROSSING_DEG = 30.0


def _meeting_arc(a: Tuple[np.ndarray, np.ndarray], b: Tuple[np.ndarray, np.ndarray]) -> float:
    """Arc position along segment ``a`` (from its first end, m) where segment ``b`` crosses it, or its point
    nearest to ``b`` when the two come within ``TOUCH_M``; NaN otherwise."""
    p, r = a[0], a[1] - a[0]
    q, s = b[0], b[1] - b[0]
    den = r[0] * s[1] - r[1] * s[0]
    if abs(den) > 1e-9:
        t = ((q - p)[0] * s[1] - (q - p)[1] * s[0]) / den
        u = ((q - p)[0] * r[1] - (q - p)[1] * r[0]) / den
        if 0.0 <= t <= 1.0 and 0.0 <= u <= 1.0:
            return float(t * np.linalg.norm(r))
    samples = b[0] + np.linspace(0.0, 1.0, 201)[:, None] * s  # [201, 2] along b
    t = np.clip(((samples - p) @ r) / max(float(r @ r), 1e-9), 0.0, 1.0)
    d = np.linalg.norm(p + t[:, None] * r - samples, axis=1)
    k = int(np.argmin(d))
    return float(t[k] * np.linalg.norm(r)) if d[k] <= TOUCH_M else float("nan")


def axis_coords(points: np.ndarray, zones: RunwayZones) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Arc position, distance from the centreline and speed along each runway's axis.

    Velocities are the differences of consecutive points (1 s apart); the first point uses the next one's.

    Shapes:
        points ``[..., T, 2]`` (T >= 2) -> three ``[..., R, T]`` arrays (m, m, m/s).
    """
    d = np.diff(points, axis=-2)
    vel = np.concatenate([d[..., :1, :], d], axis=-2)  # [..., T, 2]
    rel = points[..., None, :, :] - zones.origin[:, None, :]  # [..., R, T, 2]
    u = zones.axis[:, None, :]
    along = (rel * u).sum(-1)
    cross = np.abs(rel[..., 0] * u[..., 1] - rel[..., 1] * u[..., 0])
    return along, cross, (vel[..., None, :, :] * u).sum(-1)


def occupancy(points: np.ndarray, zones: RunwayZones, geometry: ZoneGeometry) -> np.ndarray:
    """Which runway each point occupies (strip, or short final moving towards the runway).

    Shapes:
        points ``[..., T, 2]`` (T >= 2) -> ``[..., R, T]`` bool.
    """
    return _occupancy(*axis_coords(points, zones), zones, geometry)


def _occupancy(along: np.ndarray, cross: np.ndarray, v_along: np.ndarray, zones: RunwayZones,
               cfg: ZoneGeometry) -> np.ndarray:
    lo, hi = zones.paved[:, 0, None], zones.paved[:, 1, None]
    strip = (along >= lo) & (along <= hi) & (cross <= cfg.runway_half_width_m)
    near = cross <= cfg.final_half_width_m
    final_a = near & (along < lo) & (along >= lo - cfg.final_zone_m) & (v_along > cfg.final_min_speed_mps)
    final_b = near & (along > hi) & (along <= hi + cfg.final_zone_m) & (v_along < -cfg.final_min_speed_mps)
    return strip | final_a | final_b


def runway_use(points: np.ndarray, zones: RunwayZones, cfg: ZoneGeometry) -> Tuple[np.ndarray, np.ndarray]:
    """Which runway each point occupies, and how it uses the runways crossing its own.

    An agent on runway ``j`` uses a runway ``i`` that crosses ``j`` (``via[..., i, j, t]``) while it rolls along
    ``j`` (``ROLLING_MPS`` or faster) with the intersection ahead of it (or within ``runway_half_width_m`` behind
    it), or while it stands on ``j`` (slower than ``STANDING_MPS``: a lined-up aircraft may roll either way). A
    take-off (standing, or gaining ``TAKEOFF_ACCEL_MPS2`` or more along ``j``) uses all of ``i``
    (``VIA_RUNWAY``), a landing only its stretch at the intersection (``VIA_INTERSECTION``,
    :func:`crossing_stretch`). Taxiing on or across ``j`` uses only ``j``. :func:`uses` combines the two for an
    entrant at a given place.

    Shapes:
        points ``[..., T, 2]`` (T >= 2) -> occupied ``[..., R, T]`` bool, via ``[..., R, R, T]`` int8 (``VIA_*``).
    """
    along, cross, v_along = axis_coords(points, zones)
    occ = _occupancy(along, cross, v_along, zones, cfg)
    via = np.zeros(occ.shape[:-2] + (len(zones), len(zones), occ.shape[-1]), dtype=np.int8)
    step = np.linalg.norm(np.diff(points, axis=-2), axis=-1)  # [..., T-1] m/s
    standing = np.concatenate([step[..., :1], step], axis=-1) < STANDING_MPS  # [..., T], as axis_coords' first point
    speed = np.abs(v_along)  # [..., R, T]
    gain = np.diff(speed, axis=-1)  # [..., R, T-1]
    gaining = np.concatenate([gain[..., :1], gain], axis=-1) >= TAKEOFF_ACCEL_MPS2  # [..., R, T]
    for i, j in zip(*np.nonzero(np.isfinite(zones.cross_at))):
        # i's intersection with j, as an arc position along j: cross_at[j, i]
        ahead = (zones.cross_at[j, i] - along[..., j, :]) * np.sign(v_along[..., j, :])
        rolling = occ[..., j, :] & ~standing & (speed[..., j, :] >= ROLLING_MPS) & (ahead >= -cfg.runway_half_width_m)
        takeoff = (occ[..., j, :] & standing) | (rolling & gaining[..., j, :])
        via[..., i, j, :] = np.where(takeoff, VIA_RUNWAY, np.where(rolling, VIA_INTERSECTION, VIA_NONE))
    return occ, via


def crossing_stretch(along: np.ndarray, zones: RunwayZones) -> np.ndarray:
    """Whether each point lies along runway ``i`` within ``cross_span[i, j]`` of its intersection with runway ``j``
    (arc position only: where on runway ``i``, were the point on it, a landing on ``j`` would meet it).

    Shapes:
        along ``[..., R, T]`` (arc positions, :func:`axis_coords`) -> ``[..., R, R, T]`` bool (False where the
        runways do not meet).
    """
    with np.errstate(invalid="ignore"):
        return np.abs(along[..., :, None, :] - zones.cross_at[:, :, None]) <= zones.cross_span[:, :, None]


def uses(occ: np.ndarray, via: np.ndarray, near: np.ndarray) -> np.ndarray:
    """Does an agent use a runway at the place of another: it occupies it, it takes off on a runway crossing it
    (:func:`runway_use`'s ``via`` is ``VIA_RUNWAY``), or it lands on one and the other's place lies on that
    intersection's stretch (``VIA_INTERSECTION`` and :func:`crossing_stretch`'s ``near``, of the other agent)?
    Broadcastable shapes ``[..., R, T]``, ``[..., R, R, T]``, ``[..., R, R, T]`` -> ``[..., R, T]`` bool.
    """
    return occ | ((via == VIA_RUNWAY) | ((via == VIA_INTERSECTION) & near)).any(-2)

"""Geodesy in one place: WGS84 lat/lon <-> Amelia x/y (km) <-> the internal metric frame (m).

Amelia's frame (docs/format.md §1.2): ``Range`` is the WGS84 geodesic distance from the airport
reference point and ``Bearing`` the forward azimuth there (radians, clockwise from north);
``x = Range·cos(Bearing)`` is the **north** component and ``y = Range·sin(Bearing)`` the **east**
component, both in km. The inverse goes through the geodesic *direct* problem.

The **internal metric frame** used everywhere inside the package is the same azimuthal-equidistant
frame in **metres**: ``x`` north, ``y`` east. In that plane a compass heading ``h`` (0 = north,
clockwise) points along ``(cos h, sin h)``, so ``yaw = atan2(dy, dx)`` *is* the compass heading and all
planar geometry (rotations, local frames) uses ordinary ``atan2``/rotation formulas unchanged.

The geodesic problems are solved with Vincenty's formulae on the WGS84 ellipsoid, vectorised over
numpy arrays (sub-millimetre agreement with Karney's algorithm at airport distances; the round trip
is tested to 1 cm within 10 km of the reference point).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple

import numpy as np

WGS84_A = 6378137.0
WGS84_F = 1.0 / 298.257223563
WGS84_B = (1.0 - WGS84_F) * WGS84_A
KM = 1000.0
_MAX_ITER = 200
_TOL = 1e-12


def _ab_coefficients(cos2_alpha: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    u2 = cos2_alpha * (WGS84_A**2 - WGS84_B**2) / WGS84_B**2
    big_a = 1 + u2 / 16384 * (4096 + u2 * (-768 + u2 * (320 - 175 * u2)))
    big_b = u2 / 1024 * (256 + u2 * (-128 + u2 * (74 - 47 * u2)))
    return big_a, big_b


def _delta_sigma(big_b: np.ndarray, sin_s: np.ndarray, cos_s: np.ndarray, cos2sm: np.ndarray) -> np.ndarray:
    return big_b * sin_s * (
        cos2sm
        + big_b / 4 * (cos_s * (-1 + 2 * cos2sm**2) - big_b / 6 * cos2sm * (-3 + 4 * sin_s**2) * (-3 + 4 * cos2sm**2))
    )


def geodesic_inverse(
    lat1: np.ndarray, lon1: np.ndarray, lat2: np.ndarray, lon2: np.ndarray
) -> Tuple[np.ndarray, np.ndarray]:
    """Distance (m) and forward azimuth at point 1 (radians, clockwise from north, in (-pi, pi]).

    Args:
        lat1, lon1, lat2, lon2: degrees, broadcastable arrays.

    Returns:
        ``(s12_m, azi1_rad)`` with the broadcast shape.
    """
    lat1, lon1, lat2, lon2 = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in (lat1, lon1, lat2, lon2)))
    big_l = np.radians(lon2 - lon1)
    u1 = np.arctan((1 - WGS84_F) * np.tan(np.radians(lat1)))
    u2 = np.arctan((1 - WGS84_F) * np.tan(np.radians(lat2)))
    su1, cu1, su2, cu2 = np.sin(u1), np.cos(u1), np.sin(u2), np.cos(u2)
    lam = big_l.copy()
    for _ in range(_MAX_ITER):
        sl, cl = np.sin(lam), np.cos(lam)
        sin_s = np.hypot(cu2 * sl, cu1 * su2 - su1 * cu2 * cl)
        cos_s = su1 * su2 + cu1 * cu2 * cl
        sigma = np.arctan2(sin_s, cos_s)
        safe = np.where(sin_s == 0, 1.0, sin_s)
        sin_a = cu1 * cu2 * sl / safe
        cos2_a = 1 - sin_a**2
        cos2sm = np.where(cos2_a == 0, 0.0, cos_s - 2 * su1 * su2 / np.where(cos2_a == 0, 1.0, cos2_a))
        c = WGS84_F / 16 * cos2_a * (4 + WGS84_F * (4 - 3 * cos2_a))
        lam_new = big_l + (1 - c) * WGS84_F * sin_a * (sigma + c * sin_s * (cos2sm + c * cos_s * (-1 + 2 * cos2sm**2)))
        done = np.all(np.abs(lam_new - lam) < _TOL)
        lam = lam_new
        if done:
            break
    sl, cl = np.sin(lam), np.cos(lam)
    big_a, big_b = _ab_coefficients(cos2_a)
    s12 = WGS84_B * big_a * (sigma - _delta_sigma(big_b, sin_s, cos_s, cos2sm))
    azi1 = np.arctan2(cu2 * sl, cu1 * su2 - su1 * cu2 * cl)
    coincident = sin_s == 0
    return np.where(coincident, 0.0, s12), np.where(coincident, 0.0, azi1)


def geodesic_direct(
    lat1: np.ndarray, lon1: np.ndarray, azi1_rad: np.ndarray, s12_m: np.ndarray
) -> Tuple[np.ndarray, np.ndarray]:
    """Destination (lat, lon in degrees) from a start point, forward azimuth (rad) and distance (m)."""
    lat1, lon1, azi1, s12 = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in (lat1, lon1, azi1_rad, s12_m)))
    sa1, ca1 = np.sin(azi1), np.cos(azi1)
    tu1 = (1 - WGS84_F) * np.tan(np.radians(lat1))
    cu1 = 1 / np.sqrt(1 + tu1**2)
    su1 = tu1 * cu1
    sigma1 = np.arctan2(tu1, ca1)
    sin_a = cu1 * sa1
    cos2_a = 1 - sin_a**2
    big_a, big_b = _ab_coefficients(cos2_a)
    sigma = s12 / (WGS84_B * big_a)
    for _ in range(_MAX_ITER):
        cos2sm = np.cos(2 * sigma1 + sigma)
        sin_s, cos_s = np.sin(sigma), np.cos(sigma)
        sigma_new = s12 / (WGS84_B * big_a) + _delta_sigma(big_b, sin_s, cos_s, cos2sm)
        done = np.all(np.abs(sigma_new - sigma) < _TOL)
        sigma = sigma_new
        if done:
            break
    sin_s, cos_s = np.sin(sigma), np.cos(sigma)
    cos2sm = np.cos(2 * sigma1 + sigma)
    tmp = su1 * sin_s - cu1 * cos_s * ca1
    lat2 = np.arctan2(su1 * cos_s + cu1 * sin_s * ca1, (1 - WGS84_F) * np.hypot(sin_a, tmp))
    lam = np.arctan2(sin_s * sa1, cu1 * cos_s - su1 * sin_s * ca1)
    c = WGS84_F / 16 * cos2_a * (4 + WGS84_F * (4 - 3 * cos2_a))
    big_l = lam - (1 - c) * WGS84_F * sin_a * (sigma + c * sin_s * (cos2sm + c * cos_s * (-1 + 2 * cos2sm**2)))
    return np.degrees(lat2), lon1 + np.degrees(big_l)


@dataclass(frozen=True)
class AirportFrame:
    """Amelia's local frame around one airport reference point.

    Args:
        ref_lat: reference latitude, degrees.
        ref_lon: reference longitude, degrees.
    """

    ref_lat: float
    ref_lon: float

    def range_bearing(self, lat: np.ndarray, lon: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """Amelia ``Range`` (km) and ``Bearing`` (rad, clockwise from north, (-pi, pi])."""
        s12, azi1 = geodesic_inverse(self.ref_lat, self.ref_lon, lat, lon)
        return s12 / KM, azi1

    def latlon_to_xy_km(self, lat: np.ndarray, lon: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """Amelia ``x`` (km north) and ``y`` (km east) of WGS84 points."""
        rng, brg = self.range_bearing(lat, lon)
        return rng * np.cos(brg), rng * np.sin(brg)

    def xy_km_to_latlon(self, x_km: np.ndarray, y_km: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """Inverse of :meth:`latlon_to_xy_km` through the geodesic direct problem."""
        x_km, y_km = np.asarray(x_km, dtype=np.float64), np.asarray(y_km, dtype=np.float64)
        return geodesic_direct(self.ref_lat, self.ref_lon, np.arctan2(y_km, x_km), np.hypot(x_km, y_km) * KM)

    def latlon_to_metric(self, lat: np.ndarray, lon: np.ndarray) -> np.ndarray:
        """Internal metric frame: ``[..., 2]`` metres, column 0 north, column 1 east."""
        x, y = self.latlon_to_xy_km(lat, lon)
        return np.stack([x * KM, y * KM], axis=-1)

    def metric_to_latlon(self, xy_m: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """Inverse of :meth:`latlon_to_metric`; ``xy_m`` is ``[..., 2]`` metres (north, east)."""
        xy_m = np.asarray(xy_m, dtype=np.float64)
        return self.xy_km_to_latlon(xy_m[..., 0] / KM, xy_m[..., 1] / KM)


def km_to_metric(x_km: np.ndarray, y_km: np.ndarray) -> np.ndarray:
    """Amelia x/y in km -> internal ``[..., 2]`` metres."""
    return np.stack([np.asarray(x_km) * KM, np.asarray(y_km) * KM], axis=-1)


def metric_to_km(xy_m: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Internal ``[..., 2]`` metres -> Amelia (x_km, y_km)."""
    xy_m = np.asarray(xy_m)
    return xy_m[..., 0] / KM, xy_m[..., 1] / KM

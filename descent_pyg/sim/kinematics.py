"""Longitudinal kinematics along a fixed polyline: resampled paths, speed caps, braking lookahead.

A :class:`Path` is a polyline densified so that consecutive samples are at most ``step_m`` apart; the
original vertices are kept, so every interpolated position lies exactly on the input polyline (the
segment/edge centrelines). Speed caps combine a per-sample phase cap with the curvature limit
``v <= sqrt(a_lat · R)``; :func:`lookahead_limit` turns the caps into the highest speed from which the
agent can still brake (at ``brake`` m/s²) to every later cap.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass

import numpy as np

from descent_pyg.core.geometry import wrap_angle

DEFAULT_STEP_M = 5.0


@dataclass
class Path:
    """A densified polyline with per-sample speed, acceleration and braking limits.

    Attributes:
        xy: ``[K, 2]`` sample points, metres (x north, y east).
        s: ``[K]`` arc length at each sample (``s[0] = 0``).
        heading: ``[K]`` compass heading (rad) of the piece leaving each sample (last repeats).
        v_cap: ``[K]`` speed cap (m/s) before braking lookahead.
        a_max: ``[K]`` acceleration limit (m/s²) at each sample.
        b_max: ``[K]`` braking limit (m/s², positive) at each sample.
        v_lim: ``[K]`` speed limit after braking lookahead (filled by :meth:`finalize`).
    """

    xy: np.ndarray
    s: np.ndarray
    heading: np.ndarray
    v_cap: np.ndarray
    a_max: np.ndarray
    b_max: np.ndarray
    v_lim: np.ndarray

    @property
    def length(self) -> float:
        return float(self.s[-1])

    def finalize(self) -> "Path":
        """Compute :attr:`v_lim` from the caps and cache plain lists for fast scalar look-ups."""
        self.v_lim = lookahead_limit(self.s, self.v_cap, self.b_max)
        self._s = self.s.tolist()
        self._x, self._y = self.xy[:, 0].tolist(), self.xy[:, 1].tolist()
        self._h, self._v = self.heading.tolist(), self.v_lim.tolist()
        self._a, self._b = self.a_max.tolist(), self.b_max.tolist()
        return self

    def _locate(self, s: float) -> tuple:
        i = min(max(bisect_right(self._s, s) - 1, 0), len(self._s) - 2)
        span = self._s[i + 1] - self._s[i]
        return i, (min(max(s - self._s[i], 0.0), span) / span) if span > 0 else 0.0

    def pose(self, s: float) -> tuple:
        """``(x, y, heading)`` at arc length ``s`` (clamped to the path)."""
        i, f = self._locate(s)
        return (self._x[i] + f * (self._x[i + 1] - self._x[i]), self._y[i] + f * (self._y[i + 1] - self._y[i]), self._h[i])

    def limits(self, s: float) -> tuple:
        """``(v_lim, accel, brake)`` at ``s``."""
        i, f = self._locate(s)
        return self._v[i] + f * (self._v[i + 1] - self._v[i]), self._a[i], self._b[i]


def densify(points: np.ndarray, step_m: float = DEFAULT_STEP_M) -> np.ndarray:
    """Insert points so no piece is longer than ``step_m``; drops zero-length pieces.

    Shapes:
        points ``[N, 2]`` -> ``[K, 2]`` with ``K >= 2`` when the polyline has positive length.
    """
    pts = np.asarray(points, dtype=np.float64)
    seg = np.diff(pts, axis=0)
    seg_len = np.hypot(seg[:, 0], seg[:, 1])
    keep = seg_len > 1e-6
    out = [pts[:1]]
    for a, d, n_len in zip(pts[:-1][keep], seg[keep], seg_len[keep]):
        n = max(1, int(math.ceil(n_len / step_m)))
        frac = np.arange(1, n + 1, dtype=np.float64)[:, None] / n
        out.append(a + frac * d)
    return np.concatenate(out, axis=0)


def make_path(points: np.ndarray, v_cap: float, accel: float, brake: float, step_m: float = DEFAULT_STEP_M) -> Path:
    """Path along ``points`` with constant caps (adjust the arrays, then call :meth:`Path.finalize`).

    Shapes:
        points ``[N, 2]`` metres.
    """
    xy = densify(points, step_m)
    d = np.diff(xy, axis=0)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(d[:, 0], d[:, 1]))])
    heading = np.arctan2(d[:, 1], d[:, 0]) if len(d) else np.zeros(0)
    heading = np.concatenate([heading, heading[-1:]]) if len(heading) else np.zeros(1)
    k = len(xy)
    full = lambda v: np.full(k, float(v))  # noqa: E731
    return Path(xy, s, heading, full(v_cap), full(accel), full(brake), full(v_cap))


def curvature_cap(path: Path, lat_accel: float, window_m: float, v_min: float) -> np.ndarray:
    """Curvature speed limit ``sqrt(lat_accel · R)`` per sample, ``R`` from the heading change over ±window.

    Returns:
        ``[K]`` m/s (never below ``v_min``).
    """
    unwrapped = np.unwrap(path.heading)
    lo = np.interp(path.s - window_m, path.s, unwrapped)
    hi = np.interp(path.s + window_m, path.s, unwrapped)
    span = np.minimum(path.s + window_m, path.length) - np.maximum(path.s - window_m, 0.0)
    kappa = np.abs(hi - lo) / np.maximum(span, 1e-6)
    with np.errstate(divide="ignore"):
        cap = np.sqrt(lat_accel / np.maximum(kappa, 1e-9))
    return np.maximum(cap, v_min)


def lookahead_limit(s: np.ndarray, v_cap: np.ndarray, brake: np.ndarray) -> np.ndarray:
    """Highest speed at each sample from which every later cap is reachable braking at ``brake``.

    Shapes:
        s, v_cap, brake ``[K]`` -> ``[K]``.
    """
    out = np.array(v_cap, dtype=np.float64).tolist()
    ds = np.diff(s).tolist()
    b = np.broadcast_to(np.asarray(brake, dtype=np.float64), (len(out),)).tolist()
    for i in range(len(out) - 2, -1, -1):
        reach = math.sqrt(out[i + 1] ** 2 + 2.0 * b[i] * ds[i])
        if reach < out[i]:
            out[i] = reach
    return np.asarray(out)


def stop_speed(distance: float, brake: float) -> float:
    """Highest speed that still stops within ``distance`` metres braking at ``brake``."""
    return math.sqrt(2.0 * brake * max(distance, 0.0))


def stop_speed_step(distance: float, v: float, brake: float, dt: float) -> float:
    """Highest next-step speed after which the agent can still stop within ``distance`` (trapezoidal step).

    Solves ``v'²/(2b) + v'·dt/2 <= distance - v·dt/2`` for ``v'``.
    """
    room = distance - 0.5 * v * dt
    if room <= 0.0:
        return 0.0
    half = 0.5 * brake * dt
    return -half + math.sqrt(half * half + 2.0 * brake * room)


def speed_update(v: float, v_target: float, accel: float, brake: float, dt: float) -> float:
    """Next speed: towards ``v_target`` with acceleration and braking bounds (never negative)."""
    if v_target >= v:
        return min(v_target, v + accel * dt)
    return max(max(v_target, 0.0), v - brake * dt)


def heading_difference(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Absolute wrapped difference of two headings (rad)."""
    return np.abs(wrap_angle(np.asarray(a) - np.asarray(b)))


def estimate_time(path: Path, s0: float, s1: float, v0: float = 0.0, dt: float = 1.0, max_s: float = 3600.0) -> float:
    """Seconds to drive from ``s0`` to ``s1`` along ``path`` unhindered, starting at speed ``v0``."""
    s, v, t = s0, v0, 0.0
    while s < s1 and t < max_s:
        v_lim, accel, brake = path.limits(s)
        v_new = speed_update(v, v_lim, accel, brake, dt)
        s += 0.5 * (v + v_new) * dt
        v, t = v_new, t + dt
    return t

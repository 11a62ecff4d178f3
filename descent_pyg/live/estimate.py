"""Zero-lag state estimation of one agent from raw reports: a constant-velocity Kalman filter with a jump gate.

The state is ``(x, y, vx, vy)`` in the airport's metric frame (m, m/s; x north, y east). Each report
updates it with its position and, when the report carries them, its ground speed and track as a velocity
measurement (ADS-B reports both, so the velocity is right from the first report even at a 10 s rate).
Between reports the state moves at constant velocity; process noise is white acceleration.

Gating: a report farther from the predicted position than ``gate_m + gate_accel_mps2 * dt**2 / 2`` (the
distance an agent accelerating at ``gate_accel_mps2`` strays from a straight constant-speed path in ``dt``
seconds, plus ``gate_m`` for noise and turns) is a position jump: it is rejected and leaves the state
unchanged. ``gate_resets`` consecutive rejected reports mean the track itself was wrong (its first report
was the jump, or the agent reappeared elsewhere), and the filter restarts at the newest of them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np


@dataclass(frozen=True)
class FilterParams:
    """Noise and gate settings (metres, m/s, m/s², report counts).

    ``pos_sigma_m`` 5 m and ``vel_sigma_mps`` 1 m/s are of the order of ADS-B's position and velocity accuracy
    categories for surface traffic (NACp 9-10, NACv 2) and of the simulator's sensor model (3 m correlated
    position noise, 0.4 kt and 1 % speed noise, 1.5° heading noise). ``accel_sigma_mps2`` 1.5 m/s² covers a
    take-off roll (about 2 m/s²) and braking. ``gate_m`` 30 m and ``gate_accel_mps2`` 3 m/s² give a 31.5 m gate
    after 1 s, 67.5 m after 5 s and 180 m after 10 s: a 500 m multipath jump is rejected at every rate.
    """

    pos_sigma_m: float = 5.0
    vel_sigma_mps: float = 1.0
    accel_sigma_mps2: float = 1.5
    gate_m: float = 30.0
    gate_accel_mps2: float = 3.0
    gate_resets: int = 3


class CvKalman:
    """A constant-velocity Kalman filter for one agent (module docstring).

    Shapes:
        ``state [4]`` (x, y m; vx, vy m/s) at time ``t``; ``cov [4, 4]``.
    """

    def __init__(self, params: FilterParams = FilterParams()) -> None:
        self.p = params
        self.t: Optional[float] = None
        self.state = np.zeros(4)
        self.cov = np.eye(4)
        self.misses = 0

    def position_at(self, t: float) -> np.ndarray:
        """``[2]`` predicted position at time ``t`` (m)."""
        return self.state[:2] + self.state[2:] * (t - self.t)

    def gate_radius(self, dt: float) -> float:
        """The largest distance (m) from the predicted position a report ``dt`` s later may lie."""
        return self.p.gate_m + 0.5 * self.p.gate_accel_mps2 * dt * dt

    def accepts(self, t: float, pos: np.ndarray) -> bool:
        """Gate a report at ``t`` at ``pos [2]``; counts a miss (and on the ``gate_resets``-th miss restarts the
        filter at that report, accepting it)."""
        if self.t is None:
            return True
        dt = max(0.0, t - self.t)
        if float(np.linalg.norm(pos - self.position_at(t))) <= self.gate_radius(dt):
            self.misses = 0
            return True
        self.misses += 1
        if self.misses >= self.p.gate_resets:
            self.t, self.misses = None, 0
            return True
        return False

    def update(self, t: float, pos: np.ndarray, vel: Optional[np.ndarray]) -> None:
        """Fold in a report at ``t``: ``pos [2]`` m and, when reported, ``vel [2]`` m/s."""
        if self.t is None:
            self.t = t
            self.state = np.concatenate([pos, vel if vel is not None else np.zeros(2)])
            var_v = self.p.vel_sigma_mps ** 2 if vel is not None else 100.0
            self.cov = np.diag([self.p.pos_sigma_m ** 2] * 2 + [var_v] * 2)
            return
        self._predict(max(0.0, t - self.t))
        self.t = max(self.t, t)
        if vel is not None:
            h, z = np.eye(4), np.concatenate([pos, vel])
            r = np.diag([self.p.pos_sigma_m ** 2] * 2 + [self.p.vel_sigma_mps ** 2] * 2)
        else:
            h, z = np.eye(4)[:2], pos
            r = np.eye(2) * self.p.pos_sigma_m ** 2
        s = h @ self.cov @ h.T + r
        gain = self.cov @ h.T @ np.linalg.inv(s)  # [4, m]
        self.state = self.state + gain @ (z - h @ self.state)
        self.cov = (np.eye(4) - gain @ h) @ self.cov

    def _predict(self, dt: float) -> None:
        f = np.eye(4)
        f[0, 2] = f[1, 3] = dt
        q = self.p.accel_sigma_mps2 ** 2
        g = np.array([[dt ** 4 / 4, dt ** 3 / 2], [dt ** 3 / 2, dt ** 2]]) * q  # per axis
        qm = np.zeros((4, 4))
        qm[np.ix_([0, 2], [0, 2])] = g
        qm[np.ix_([1, 3], [1, 3])] = g
        self.state = f @ self.state
        self.cov = f @ self.cov @ f.T + qm


def velocity_xy(speed_kt: float, heading_deg: float) -> np.ndarray:
    """``[2]`` (north, east) m/s of a ground speed (kt) along a compass track (deg)."""
    v = speed_kt * 1852.0 / 3600.0
    h = np.radians(heading_deg)
    return np.array([v * np.cos(h), v * np.sin(h)])

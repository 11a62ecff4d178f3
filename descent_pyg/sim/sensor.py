"""Sensor model: noise-free 1 Hz truth -> Amelia-processed surveillance rows.

Mimics what AmeliaSWIM's processing leaves in a CSV (docs/format.md §1.1): reports at 1 Hz with
correlated position noise (a few metres), heading and speed noise; dropout bursts whose rows become
``[INT]`` and are filled by linear interpolation; heading unwrapped, then every smoothed field gets a
centred rolling mean of 5 (``min_periods=1``); Range/Bearing from the reference point; rows with
``Altitude >= max_alt`` or outside the geofence removed (counted and logged by the caller).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, List

import numpy as np
from scipy.signal import lfilter

from descent_pyg.core.airports import Airport
from descent_pyg.sim.params import FT, KNOT

SMOOTH_WINDOW = 5
OBS_FIELDS = ("t", "ID", "Altitude", "Speed", "Heading", "Lat", "Lon", "Range", "Bearing", "Type", "org", "x", "y")


@dataclass(frozen=True)
class SensorParams:
    """Noise and dropout model (metres, degrees, knots, feet, probabilities per second)."""

    pos_sigma_m: float = 3.0
    pos_rho: float = 0.98
    heading_sigma_deg: float = 1.5
    speed_sigma_kt: float = 0.4
    speed_rel_sigma: float = 0.01
    alt_sigma_ft: float = 10.0
    drop_start_p: float = 0.015
    drop_mean_len_s: float = 3.0
    moving_mps: float = 0.1


@dataclass
class Truth:
    """Noise-free 1 Hz record of one track.

    Attributes:
        track_id: Amelia ``ID``.
        type_code: Amelia Type (0 aircraft, 1 vehicle, 2 unknown).
        t: ``[T]`` integer seconds (consecutive).
        xy: ``[T, 2]`` metres (x north, y east).
        alt_m: ``[T]`` altitude above the field, metres.
        speed: ``[T]`` m/s.
        heading: ``[T]`` compass heading, rad.
        on_ground: ``[T]`` bool.
    """

    track_id: int
    type_code: int
    t: np.ndarray
    xy: np.ndarray
    alt_m: np.ndarray
    speed: np.ndarray
    heading: np.ndarray
    on_ground: np.ndarray


def rolling_mean(values: np.ndarray, window: int = SMOOTH_WINDOW) -> np.ndarray:
    """Centred rolling mean with ``min_periods=1`` (pandas semantics), along axis 0."""
    n = len(values)
    half = window // 2
    csum = np.concatenate([[0.0], np.cumsum(values, dtype=np.float64)])
    idx = np.arange(n)
    lo = np.clip(idx - half, 0, n)
    hi = np.clip(idx + half + 1, 0, n)
    return (csum[hi] - csum[lo]) / (hi - lo)


def dropout_mask(n: int, rng: np.random.Generator, p: SensorParams) -> np.ndarray:
    """``[n]`` bool, True where a real report exists; the first and last rows are always reports."""
    keep = np.ones(n, dtype=bool)
    starts = np.flatnonzero(rng.random(n) < p.drop_start_p)
    lengths = rng.geometric(1.0 / p.drop_mean_len_s, size=len(starts))
    for a, ln in zip(starts, lengths):
        keep[a : a + ln] = False
    keep[0] = keep[-1] = True
    return keep


def _fill(values: np.ndarray, keep: np.ndarray) -> np.ndarray:
    idx = np.arange(len(values))
    return np.interp(idx, idx[keep], values[keep])


def observe_track(truth: Truth, rng: np.random.Generator, p: SensorParams) -> Dict[str, np.ndarray]:
    """Noisy, interpolated, unsmoothed observation of one track in the metric frame."""
    n = len(truth.t)
    b = [p.pos_sigma_m * np.sqrt(1.0 - p.pos_rho**2)]
    zi = np.array([p.pos_rho * p.pos_sigma_m])
    noise = np.stack([lfilter(b, [1.0, -p.pos_rho], rng.standard_normal(n), zi=zi * rng.standard_normal())[0] for _ in range(2)], -1)
    xy = truth.xy + noise
    moving = truth.speed > p.moving_mps
    spd_kt = truth.speed / KNOT
    spd_kt = np.where(moving, np.maximum(spd_kt + rng.normal(0, 1, n) * (p.speed_sigma_kt + p.speed_rel_sigma * spd_kt), 0.0), 0.0)
    hdg = np.degrees(np.unwrap(truth.heading)) + rng.normal(0, p.heading_sigma_deg, n)
    alt_ft = np.where(truth.on_ground, 0.0, truth.alt_m / FT + rng.normal(0, p.alt_sigma_ft, n))
    keep = dropout_mask(n, rng, p)
    cols = {"x_m": xy[:, 0], "y_m": xy[:, 1], "Speed": spd_kt, "Heading": hdg, "Altitude": alt_ft}
    out = {k: _fill(v, keep) for k, v in cols.items()}
    out["org"] = keep
    out["t"] = truth.t.astype(np.int64)
    return out


def process_tracks(truths: List[Truth], airport: Airport, rng: np.random.Generator, p: SensorParams) -> Dict[str, np.ndarray]:
    """Observe every track and apply Amelia's processing; returns row-aligned arrays of :data:`OBS_FIELDS`.

    Rows are ordered by (track order, time). Rows failing ``Altitude < max_alt`` or the fence test
    are removed; ``removed_alt`` and ``removed_fence`` (0-d arrays) count them.
    """
    frame = airport.frame
    parts = []
    for tr in truths:
        obs = observe_track(tr, rng, p)
        lat, lon = frame.metric_to_latlon(np.stack([obs["x_m"], obs["y_m"]], -1))
        sm = {k: rolling_mean(obs[k]) for k in ("Altitude", "Speed", "Heading")}
        sm["Lat"], sm["Lon"] = rolling_mean(lat), rolling_mean(lon)
        sm["Heading"] = np.mod(sm["Heading"], 360.0)
        sm.update(t=obs["t"], org=obs["org"], ID=np.full(len(obs["t"]), tr.track_id, np.int64),
                  Type=np.full(len(obs["t"]), float(tr.type_code)))
        parts.append(sm)
    keys = ("t", "ID", "Altitude", "Speed", "Heading", "Lat", "Lon", "Type", "org")
    rows = {k: np.concatenate([q[k] for q in parts]) if parts else np.zeros(0) for k in keys}
    rng_km, brg = frame.range_bearing(rows["Lat"], rows["Lon"])
    rows.update(Range=rng_km, Bearing=brg, x=rng_km * np.cos(brg), y=rng_km * np.sin(brg))
    ok_alt = rows["Altitude"] < airport.max_alt_ft
    ok_fence = airport.inside_fence(rows["Lat"], rows["Lon"]) if len(rows["Lat"]) else np.zeros(0, bool)
    ok = ok_alt & ok_fence
    out = {k: rows[k][ok] for k in OBS_FIELDS}
    out["removed_alt"] = np.asarray(int((~ok_alt).sum()))
    out["removed_fence"] = np.asarray(int((ok_alt & ~ok_fence).sum()))
    return out

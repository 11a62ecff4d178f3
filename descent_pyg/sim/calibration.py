"""Calibration statistics of simulated traffic (RESULTS.md, "Simulator") and one PNG per airport.

Statistics come from the simulator's own written rows (:attr:`SimReport.hour_rows`, exactly what the
CSVs hold), so this module needs nothing above ``sim`` in the import order; the speed histogram by
phase uses the noise-free truth (phases are not in the CSV).

- ``path50_mean_m``: mean over (window, agent) of the path length travelled in the 50 s after the
  10th frame, for agents present in all 60 frames of windows starting every ``WINDOW_STRIDE`` s
  (``path50_moving_mean_m``: the same over non-stationary agents);
- ``stationary_share``: share of those agents whose reported speed stays below 1 kt;
- ``top_speed_mps`` (ground and overall), ``agents_per_frame`` (mean, median, p95), takeoffs /
  landings / crossings per hour, ``speed_hist_by_phase`` (m/s bins :data:`SPEED_BINS`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Dict, Iterator, List, Mapping, Tuple

import numpy as np

from descent_pyg.sim.params import KNOT
from descent_pyg.sim.vehicles import PHASES

WINDOW = 60
HIST = 10
WINDOW_STRIDE = 10
STATIONARY_KT = 1.0
KM = 1000.0
HOUR_S = 3600
SPEED_BINS = (0.0, 0.5, 2.0, 5.0, 10.0, 15.0, 20.0, 30.0, 50.0, 70.0, 100.0)

Rows = Mapping[str, np.ndarray]


def _hour_tracks(rows: Rows) -> Iterator[Tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Per track of one written hour: ``present [3600]``, ``xy [3600, 2]`` metres, ``speed_kt [3600]``."""
    t0 = int(rows["t"].min()) // HOUR_S * HOUR_S
    order = np.lexsort((rows["t"], rows["ID"]))
    ids = rows["ID"][order]
    cuts = np.flatnonzero(np.diff(ids)) + 1
    for sel in np.split(order, cuts):
        frame = rows["t"][sel] - t0
        present = np.zeros(HOUR_S, dtype=bool)
        present[frame] = True
        xy = np.zeros((HOUR_S, 2))
        xy[frame] = np.stack([rows["x"][sel], rows["y"][sel]], -1) * KM
        speed = np.zeros(HOUR_S)
        speed[frame] = rows["Speed"][sel]
        yield present, xy, speed


def window_stats(rows: Rows) -> Tuple[np.ndarray, np.ndarray]:
    """Future-50 s path lengths (m) and stationary flags of the full-window agents of one written hour.

    Shapes:
        rows: row-aligned arrays with keys ``t, ID, x, y, Speed`` -> two ``[W]`` arrays.
    """
    lengths, still = [], []
    starts = np.arange(0, HOUR_S - WINDOW + 1, WINDOW_STRIDE)
    for present, xy, speed in _hour_tracks(rows):
        full = np.convolve(present, np.ones(WINDOW), "valid")[starts] == WINDOW  # [S]
        if not full.any():
            continue
        step = np.r_[np.linalg.norm(np.diff(xy, axis=0), axis=1), 0.0]  # step[i]: i -> i + 1
        csum = np.r_[0.0, np.cumsum(step)]
        s = starts[full]
        lengths.append(csum[s + WINDOW - 1] - csum[s + HIST - 1])
        still.append(np.array([speed[a : a + WINDOW].max() < STATIONARY_KT for a in s.tolist()]))
    if not lengths:
        return np.zeros(0), np.zeros(0, bool)
    return np.concatenate(lengths), np.concatenate(still)


def _speed_hist(truths: List[list]) -> Dict[str, List[int]]:
    hist = {}
    for name_i, name in enumerate(PHASES):
        v = np.concatenate([tr.speed[(tr.phase == name_i) & (tr.t >= 0)] for day in truths for tr in day] or [np.zeros(0)])
        if len(v):
            hist[name] = np.histogram(v, bins=SPEED_BINS)[0].tolist()
    return hist


def airport_stats(hour_rows: List[Rows], truths: List[list], counts: Dict[str, int]) -> Dict[str, object]:
    """Calibration statistics of one airport from its written hours (and truth for the phase histogram)."""
    lengths, still, per_frame, top, top_ground = [], [], [], 0.0, 0.0
    for rows in hour_rows:
        ln, st = window_stats(rows)
        lengths.append(ln)
        still.append(st)
        per_frame.append(np.bincount(rows["t"] - int(rows["t"].min()) // HOUR_S * HOUR_S, minlength=HOUR_S))
        spd = rows["Speed"] * KNOT
        top = max(top, float(spd.max()))
        ground = rows["Altitude"] <= rows["Altitude"].min() + 1e-9
        top_ground = max(top_ground, float(spd[ground].max()) if ground.any() else 0.0)
    ln, st, pf = np.concatenate(lengths), np.concatenate(still), np.concatenate(per_frame)
    hours = float(len(hour_rows))
    return {
        "path50_mean_m": float(ln.mean()) if len(ln) else float("nan"),
        "path50_moving_mean_m": float(ln[~st].mean()) if (~st).any() else float("nan"),
        "full_window_agents": int(len(ln)),
        "stationary_share": float(st.mean()) if len(st) else float("nan"),
        "top_speed_mps": top, "top_ground_speed_mps": top_ground,
        "agents_per_frame": {"mean": float(pf.mean()), "median": float(np.median(pf)), "p95": float(np.percentile(pf, 95))},
        "per_hour": {k: counts.get(k, 0) / hours for k in ("takeoffs", "landings", "crossings", "go_arounds")},
        "speed_bins_mps": list(SPEED_BINS), "speed_hist_by_phase": _speed_hist(truths),
    }


def plot_hour(path: Path, world: object, rows: Rows, title: str) -> Path:
    """Small PNG of one written hour of tracks over the airfield graph, coloured by speed (m/s)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 7), dpi=80)
    xy = world.xy
    for u, v in world.graph.edges():
        ax.plot([xy[u, 1], xy[v, 1]], [xy[u, 0], xy[v, 0]], color="0.75", lw=0.4, zorder=1)
    sc = ax.scatter(rows["y"] * KM, rows["x"] * KM, c=rows["Speed"] * KNOT, s=0.3, cmap="viridis", vmin=0, vmax=30,
                    zorder=2, rasterized=True, linewidths=0)
    fig.colorbar(sc, ax=ax, label="speed (m/s, clipped at 30)", shrink=0.8)
    ax.set_aspect("equal")
    ax.set_xlabel("y east (m)")
    ax.set_ylabel("x north (m)")
    ax.set_title(title)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


def calibrate(report: object, png_dir: Path) -> Dict[str, object]:
    """Statistics for every airport of a :class:`~descent_pyg.sim.simulate.SimReport` kept with truth.

    Writes ``png_dir/sim_<icao>.png`` (the first written hour) per airport.
    """
    out = {}
    for icao, files in report.files.items():
        hours = report.hour_rows.get(icao, [])
        if not hours:
            continue
        stats = airport_stats(hours, report.truth.get(icao, []), report.counts[icao])
        stats["seconds_per_hour"] = report.seconds_per_hour_by_airport.get(icao)
        if icao in report.worlds:
            stats["png"] = str(plot_hour(Path(png_dir) / f"sim_{icao.lower()}.png", report.worlds[icao], hours[0], files[0].stem))
        out[icao] = stats
    return out

"""Calibration statistics of a simulated data root (issue 3, item 3) and one PNG per airport.

Statistics come from the *written* CSVs, read back with the project's reader
(:func:`descent_pyg.data.amelia_csv.read_track_file`), except the speed histogram by phase, which
needs the simulator's noise-free truth (phases are not in the CSV).

- ``path50_mean_m``: mean over (window, agent) of the path length travelled in the 50 s after the
  10th frame, for agents present in all 60 frames of windows starting every ``WINDOW_STRIDE`` s;
- ``stationary_share``: share of those agents whose reported speed stays below 1 kt;
- ``top_speed_mps`` (ground and overall), ``agents_per_frame`` (mean, median, p95), takeoffs /
  landings / crossings per hour, ``speed_hist_by_phase`` (m/s bins :data:`SPEED_BINS`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Dict, List

import numpy as np

from descent_pyg.data.amelia_csv import SPEED, X, Y, Z, read_track_file
from descent_pyg.sim.params import KNOT
from descent_pyg.sim.vehicles import PHASES

WINDOW = 60
HIST = 10
WINDOW_STRIDE = 10
STATIONARY_KT = 1.0
SPEED_BINS = (0.0, 0.5, 2.0, 5.0, 10.0, 15.0, 20.0, 30.0, 50.0, 70.0, 100.0)


def window_stats(values: np.ndarray, present: np.ndarray) -> tuple:
    """Future-50 s path lengths (m) and stationary flags of full-window agents of one file.

    Shapes:
        values ``[N, T, 9]``, present ``[N, T]`` -> two ``[W]`` arrays.
    """
    lengths, still = [], []
    for start in range(0, present.shape[1] - WINDOW + 1, WINDOW_STRIDE):
        sel = present[:, start : start + WINDOW].all(1)
        if not sel.any():
            continue
        xy = values[sel, start + HIST - 1 : start + WINDOW][..., [X, Y]] * 1000.0
        lengths.append(np.linalg.norm(np.diff(xy, axis=1), axis=-1).sum(1))
        still.append(values[sel, start : start + WINDOW, SPEED].max(1) < STATIONARY_KT)
    if not lengths:
        return np.zeros(0), np.zeros(0, bool)
    return np.concatenate(lengths), np.concatenate(still)


def airport_stats(files: List[Path], truths: List[list], counts: Dict[str, int], hours: float) -> Dict[str, object]:
    """Calibration statistics of one airport."""
    lengths, still, per_frame, top, top_ground = [], [], [], 0.0, 0.0
    for path in files:
        tf = read_track_file(path)
        ln, st = window_stats(tf.values, tf.present)
        lengths.append(ln)
        still.append(st)
        per_frame.append(tf.present.sum(0))
        spd = tf.values[..., SPEED] * KNOT
        top = max(top, float(np.nanmax(spd)))
        ground = tf.present & (tf.values[..., Z] <= np.nanmin(tf.values[..., Z]) + 1e-9)
        top_ground = max(top_ground, float(spd[ground].max()) if ground.any() else 0.0)
    ln, st, pf = np.concatenate(lengths), np.concatenate(still), np.concatenate(per_frame)
    hist = {}
    for name_i, name in enumerate(PHASES):
        v = np.concatenate([tr.speed[(tr.phase == name_i) & (tr.t >= 0)] for day in truths for tr in day] or [np.zeros(0)])
        if len(v):
            hist[name] = np.histogram(v, bins=SPEED_BINS)[0].tolist()
    return {
        "path50_mean_m": float(ln.mean()) if len(ln) else float("nan"),
        "path50_moving_mean_m": float(ln[~st].mean()) if (~st).any() else float("nan"),
        "full_window_agents": int(len(ln)),
        "stationary_share": float(st.mean()) if len(st) else float("nan"),
        "top_speed_mps": top, "top_ground_speed_mps": top_ground,
        "agents_per_frame": {"mean": float(pf.mean()), "median": float(np.median(pf)), "p95": float(np.percentile(pf, 95))},
        "per_hour": {k: counts.get(k, 0) / hours for k in ("takeoffs", "landings", "crossings", "go_arounds")},
        "speed_bins_mps": list(SPEED_BINS), "speed_hist_by_phase": hist,
    }


def plot_hour(path: Path, world: object, csv_path: Path) -> Path:
    """PNG of one hour of tracks over the airfield graph, coloured by speed (m/s)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tf = read_track_file(csv_path)
    fig, ax = plt.subplots(figsize=(10, 10), dpi=100)
    xy = world.xy
    for u, v in world.graph.edges():
        ax.plot([xy[u, 1], xy[v, 1]], [xy[u, 0], xy[v, 0]], color="0.75", lw=0.5, zorder=1)
    m = tf.present
    sc = ax.scatter(tf.values[..., Y][m] * 1000.0, tf.values[..., X][m] * 1000.0, c=tf.values[..., SPEED][m] * KNOT,
                    s=0.5, cmap="viridis", vmin=0, vmax=30, zorder=2)
    fig.colorbar(sc, ax=ax, label="speed (m/s, clipped at 30)")
    ax.set_aspect("equal")
    ax.set_xlabel("y east (m)")
    ax.set_ylabel("x north (m)")
    ax.set_title(csv_path.stem)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


def calibrate(report: object, out_root: Path) -> Dict[str, object]:
    """Statistics for every airport of a :class:`~descent_pyg.sim.simulate.SimReport` kept with truth."""
    out = {}
    for icao, files in report.files.items():
        truths = report.truth.get(icao, [])
        stats = airport_stats(files, truths, report.counts[icao], float(len(files)))
        if files and icao in report.worlds:
            stats["png"] = str(plot_hour(Path(out_root) / "calibration" / f"{icao.lower()}_tracks.png", report.worlds[icao], files[0]))
        out[icao] = stats
    return out

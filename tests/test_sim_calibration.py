"""Calibration statistics on tiny synthetic written hours, and the simulator's import direction."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

import descent_pyg.sim as sim_pkg
from descent_pyg.sim.calibration import HOUR_S, WINDOW, WINDOW_STRIDE, airport_stats, window_stats
from descent_pyg.sim.params import KNOT

FORBIDDEN = ("descent_pyg.data", "descent_pyg.training", "descent_pyg.model", "descent_pyg.reports", "descent_pyg.cli")


def _rows(hour: int = 0) -> dict:
    """Hour ``hour``: track 1 drives north at 10 m/s, track 2 is parked, track 3 is seen for 30 s only."""
    t = np.arange(HOUR_S)
    tracks = [
        (1, t, t * 10.0, np.zeros(HOUR_S), np.full(HOUR_S, 10.0 / KNOT)),
        (2, t, np.full(HOUR_S, 500.0), np.full(HOUR_S, 200.0), np.zeros(HOUR_S)),
        (3, t[:30], np.zeros(30), np.zeros(30), np.zeros(30)),
    ]
    parts = {k: [] for k in ("t", "ID", "x", "y", "Speed", "Altitude")}
    for tid, tt, x, y, spd in tracks[::-1]:  # rows not in (ID, t) order on purpose
        parts["t"].append(tt + hour * HOUR_S)
        parts["ID"].append(np.full(len(tt), tid))
        parts["x"].append(x / 1000.0)
        parts["y"].append(y / 1000.0)
        parts["Speed"].append(spd)
        parts["Altitude"].append(np.zeros(len(tt)))
    return {k: np.concatenate(v) for k, v in parts.items()}


def test_window_stats_path_length_and_stationary():
    lengths, still = window_stats(_rows(hour=2))
    n_windows = len(range(0, HOUR_S - WINDOW + 1, WINDOW_STRIDE))
    assert len(lengths) == 2 * n_windows  # track 3 is never present for a whole window
    moving = lengths[~still]
    assert len(moving) == n_windows and np.allclose(moving, 500.0)  # 50 s at 10 m/s
    assert np.allclose(lengths[still], 0.0)


def test_window_stats_gap_breaks_full_window():
    rows = _rows()
    keep = ~((rows["ID"] == 1) & (rows["t"] == 100))  # one missing report of the moving track
    lengths, still = window_stats({k: v[keep] for k, v in rows.items()})
    starts = np.arange(0, HOUR_S - WINDOW + 1, WINDOW_STRIDE)
    assert (~still).sum() == np.sum((starts > 100) | (starts + WINDOW <= 100))


def test_airport_stats_summary():
    stats = airport_stats([_rows()], [], {"takeoffs": 12, "landings": 10, "crossings": 4})
    assert stats["stationary_share"] == pytest.approx(0.5)
    assert stats["path50_mean_m"] == pytest.approx(250.0) and stats["path50_moving_mean_m"] == pytest.approx(500.0)
    assert stats["agents_per_frame"]["mean"] == pytest.approx(2.0 + 30.0 / HOUR_S) and stats["agents_per_frame"]["p95"] == 2.0
    assert stats["per_hour"]["takeoffs"] == 12.0 and stats["top_speed_mps"] == pytest.approx(10.0)


def test_sim_imports_only_lower_layers():
    for path in sorted(Path(sim_pkg.__file__).parent.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            assert not any(n.startswith(FORBIDDEN) for n in names), (path.name, names)

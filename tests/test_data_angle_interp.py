"""Absent steps of an agent turning through north are filled on the circle.

A crafted KBOS file: agent 1 turns clockwise at 2 deg/s from 300 deg through north while it crosses the
-x axis south of the reference point (Bearing through +-pi); its rows are absent for frames 25..34, agent
2 (present throughout) keeps those frames in the file. Read by the real reader and scene index.
"""

from __future__ import annotations


import numpy as np
import pytest

from descent_pyg.core.airports import get_airport
from descent_pyg.core.config import SceneConfig
from descent_pyg.data.amelia_csv import BEARING, HEADING, read_track_file
from descent_pyg.data.scene_index import SceneIndex, _interp_angle
from test_data_fixtures import HEADER

GAP = range(25, 35)
FRAMES = np.arange(60)


def _rows(agent: int, frames: np.ndarray, heading: np.ndarray, x: np.ndarray, y: np.ndarray) -> list:
    lat, lon = get_airport("KBOS").frame.xy_km_to_latlon(x, y)
    return [f"{f},{agent},50.0,20.0,{h:.4f},{la:.8f},{lo:.8f},{np.hypot(a, b):.6f},{np.arctan2(b, a):.6f},0.0,[ORG],"
            f"{a:.6f},{b:.6f}" for f, h, la, lo, a, b in zip(frames, heading, lat, lon, x, y)]


@pytest.fixture(scope="module")
def scene(tmp_path_factory: pytest.TempPathFactory):
    keep = ~np.isin(FRAMES, GAP)
    f1 = FRAMES[keep]
    turn = _rows(1, f1, (300.0 + 2.0 * f1) % 360.0, np.full(f1.size, -1.0), 0.01 * (29.5 - f1))
    other = _rows(2, FRAMES, np.full(60, 90.0), np.full(60, 0.5), 0.005 * FRAMES)
    lines = sorted(turn + other, key=lambda r: (int(r.split(",")[0]), int(r.split(",")[1])))
    path = tmp_path_factory.mktemp("north") / "KBOS_1_1672531200.csv"
    path.write_text(HEADER + "\n" + "\n".join(lines) + "\n")
    tf = read_track_file(path)
    assert tf.dropped == {} and not tf.present[0, list(GAP)].any()
    index = SceneIndex.build([tf], SceneConfig(), np.zeros((0, 2)))
    assert len(index) == 1
    return index.scene(0)


def test_heading_gap_across_north_follows_the_short_arc(scene) -> None:
    gap = np.asarray(GAP)
    got = scene.seq[0, gap, HEADING]
    np.testing.assert_allclose(got, (300.0 + 2.0 * gap) % 360.0, atol=1e-9)  # 350 ... 358, 0, 2 ... 8
    assert ((got >= 0.0) & (got < 360.0)).all()
    assert np.abs(got - 180.0).min() > 150.0  # the straight np.interp gave ~180 deg here


def test_bearing_gap_across_pi_stays_near_pi(scene) -> None:
    gap = np.asarray(GAP)
    got = scene.seq[0, gap, BEARING]
    exact = np.arctan2(0.01 * (29.5 - gap), -1.0)
    assert ((got > -np.pi) & (got <= np.pi)).all()
    np.testing.assert_allclose(np.angle(np.exp(1j * (got - exact))), 0.0, atol=1e-4)
    assert np.abs(got).min() > 3.0


def test_known_steps_and_other_columns_unchanged(scene) -> None:
    present = ~np.isin(FRAMES, GAP)
    np.testing.assert_allclose(scene.seq[0, present, HEADING], (300.0 + 2.0 * FRAMES[present]) % 360.0, atol=1e-4)
    np.testing.assert_allclose(scene.seq[0, np.asarray(GAP), 7], 0.01 * (29.5 - np.asarray(GAP)), atol=1e-9)  # y
    assert not scene.mask[0, np.asarray(GAP)].any()


def test_wrap_never_returns_the_excluded_end() -> None:
    # the midpoint of 0 and 360 - 1e-13 is -5e-14: mod 360 would round up to 360.0, outside [0, 360)
    heading = _interp_angle(np.array([1]), np.array([0, 2]), np.array([0.0, 360.0 - 1e-13]), 360.0, 0.0, True)
    assert 0.0 <= heading[0] < 360.0
    bearing = _interp_angle(np.array([1]), np.array([0, 2]), np.array([np.pi, -np.pi + 1e-15]), 2 * np.pi, -np.pi,
                            False)
    assert -np.pi < bearing[0] <= np.pi

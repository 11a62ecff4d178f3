"""Plausible-range and number-spelling checks of the CSV reader."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from descent_pyg.core.airports import get_airport
from descent_pyg.core.config import SceneConfig
from descent_pyg.core.errors import DescentInputError
from descent_pyg.core.limits import plausible_ranges, read_limits
from descent_pyg.data.amelia_csv import COLUMNS, RANGE_REASONS, read_track_file
from descent_pyg.data.scene_index import build_airport_index
from test_data_fixtures import HEADER, row_text, track

RANGES = plausible_ranges(get_airport("KBOS"))
GOOD = [row_text(*r) for r in track(1, range(6))]


def _read_with(tmp_path: Path, col: str, text: str, row: int = 3):
    """The six good rows with ``col`` of data row ``row`` (1-based) replaced by ``text``."""
    cells = GOOD[row - 1].split(",")
    cells[COLUMNS.index(col)] = text
    lines = GOOD[: row - 1] + [",".join(cells)] + GOOD[row:]
    path = tmp_path / "KBOS_1_100.csv"
    path.write_text(HEADER + "\n" + "\n".join(lines) + "\n")
    return read_track_file(path)


@pytest.mark.parametrize("col", list(RANGE_REASONS))
def test_huge_finite_value_dropped_naming_file_row_field(tmp_path: Path, col: str,
                                                         caplog: pytest.LogCaptureFixture) -> None:
    tf = _read_with(tmp_path, col, "1e308")
    reason = "non_numeric" if col in ("Frame", "ID") else RANGE_REASONS[col]  # 1e308 is no int64
    assert tf.dropped == {reason: 1} and tf.num_rows == 5
    assert "KBOS_1_100.csv" in caplog.text and "row 3" in caplog.text and f"'{col}'" in caplog.text


@pytest.mark.parametrize("col", [c for c in RANGE_REASONS if c not in ("Frame", "ID")])
def test_one_ulp_outside_dropped_edges_kept(tmp_path: Path, col: str) -> None:
    lo, hi = RANGES[col]
    for value in (np.nextafter(lo, -np.inf), np.nextafter(hi, np.inf)):
        assert _read_with(tmp_path, col, repr(float(value))).dropped == {RANGE_REASONS[col]: 1}
    for value in (lo, hi):
        assert _read_with(tmp_path, col, repr(float(value))).dropped == {}


def test_ranges_are_those_documented() -> None:
    assert RANGES["Heading"] == (0.0, 360.0) and RANGES["Speed"] == (0.0, 1000.0)
    assert RANGES["Altitude"] == (-2000.0, 2019.0 + 2000.0) and RANGES["Frame"][0] == RANGES["ID"][0] == 0
    assert RANGES["Bearing"][1] == pytest.approx(np.pi + 1e-4)
    bounds = get_airport("KBOS").fence_bounds_metric() / 1000.0  # fence box widened by 40 km
    np.testing.assert_allclose([RANGES["x"][0], RANGES["y"][1]], [bounds[0, 0] - 40.0, bounds[1, 1] + 40.0])
    assert 41.9 < RANGES["Lat"][0] < 42.0 and RANGES["Range"][1] == pytest.approx(61.3, abs=0.1)


@pytest.mark.parametrize("text,reason", [
    ("1_000", "non_numeric"), ("0x1p3", "non_numeric"), ("١٢", "non_numeric"), ("１２", "non_numeric"),
    ("Infinity", "non_finite"), ("-0.0", None), (" 12", None), ("12 ", None), ("1.2e+01", None), ("+12", None),
    ("5e-324", None),
])
def test_number_spellings(tmp_path: Path, text: str, reason: str) -> None:
    tf = _read_with(tmp_path, "Speed", text)
    assert tf.dropped == ({reason: 1} if reason else {})
    if reason is None:
        assert tf.values[0, 2, 0] == float(text)


def test_int_columns_refuse_foreign_spellings(tmp_path: Path) -> None:
    assert _read_with(tmp_path, "ID", "1_0").dropped == {"non_numeric": 1}
    assert _read_with(tmp_path, "Frame", "-1").dropped == {"frame_range": 1}
    assert _read_with(tmp_path, "ID", " 1").dropped == {}


def test_limits_altitude_outside_envelope_refused(tmp_path: Path) -> None:
    path = tmp_path / "limits.json"
    path.write_text('{"ref_lat": 42.0, "ref_lon": -71.0, "limits": {"Altitude": {"min": -1e308, "max": 1e308}}}')
    with pytest.raises(DescentInputError, match="limits.Altitude"):
        read_limits(path)


def test_huge_position_no_longer_crashes_the_scene_index(tmp_path: Path) -> None:
    """The reported crash: x = 1e308 overflowed to inf in metres inside cKDTree.query."""
    rows = [row_text(*r) for r in track(1, range(62)) + track(2, range(62), y=0.3)]
    rows[7] = rows[7].rsplit(",", 2)[0] + ",1e308,0.0"
    folder = tmp_path / "raw_trajectories" / "kbos"
    folder.mkdir(parents=True)
    (folder / "KBOS_1_1672531200.csv").write_text(HEADER + "\n" + "\n".join(rows) + "\n")
    index = build_airport_index(tmp_path, "KBOS", SceneConfig(), np.array([[0.1, 0.0]]))
    assert index.stats["dropped"] == {"x_range": 1} and len(index) > 0
    assert np.isfinite(index.scene_scores).all()

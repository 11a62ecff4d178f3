"""CSV reader: columns, file names, dense arrays, dropped rows by reason."""

from pathlib import Path

import numpy as np
import pytest

from descent_pyg.core.errors import DescentInputError
from descent_pyg.data.amelia_csv import SEQ_FIELDS, parse_track_name, read_track_file
from test_data_fixtures import HEADER, row_text, track, write_csv

LIMITS = {"limits": {"Altitude": {"min": 0.0, "max": 200.0}}}


def test_name_forms(tmp_path: Path) -> None:
    assert parse_track_name(Path("KBOS_1_1672531200.csv")) == ("KBOS", 1672531200)
    assert parse_track_name(Path("kdca_0_253_1681228800.csv")) == ("KDCA", 1681228800)
    with pytest.raises(DescentInputError, match="file name"):
        parse_track_name(Path("KBOS_x_1672531200.csv"))
    with pytest.raises(DescentInputError):
        parse_track_name(Path("KBOS.csv"))


def test_dense_arrays(tmp_path: Path) -> None:
    rows = track(7, [0, 1, 2], org=[True, False, True]) + track(3, [1, 2], typ=1)
    tf = read_track_file(write_csv(tmp_path / "KBOS_1_100.csv", rows), LIMITS)
    assert tf.frames.tolist() == [0, 1, 2] and tf.agent_ids.tolist() == [3, 7]
    assert tf.agent_type.tolist() == [1, 0]
    assert tf.present.tolist() == [[False, True, True], [True, True, True]]
    assert tf.org[1].tolist() == [True, False, True]
    assert tf.values.shape == (2, 3, len(SEQ_FIELDS))
    assert np.isnan(tf.values[0, 0]).all()
    np.testing.assert_allclose(tf.values[1, :, -1], 0.5)  # z = (100 - 0) / 200
    np.testing.assert_allclose(tf.values[1, :, 6], [0.0, 0.02, 0.04])
    assert tf.unix_start == 100 and tf.dropped == {}


def test_frames_keep_file_order(tmp_path: Path) -> None:
    rows = track(1, [5, 6]) + track(2, [2, 3])
    tf = read_track_file(write_csv(tmp_path / "KBOS_1_100.csv", rows), LIMITS)
    assert tf.frames.tolist() == [5, 6, 2, 3]


@pytest.mark.parametrize("header,field", [
    (HEADER.replace("Speed", "Spd"), "Spd"),
    (HEADER.replace(",x,y", ",x"), "y"),
    (HEADER + ",extra", "extra"),
    (HEADER.replace("Lat,Lon", "Lon,Lat"), "Lat"),
])
def test_header_errors(tmp_path: Path, header: str, field: str) -> None:
    path = write_csv(tmp_path / "KBOS_1_100.csv", track(1, [0, 1]), header=header)
    with pytest.raises(DescentInputError) as err:
        read_track_file(path, LIMITS)
    assert err.value.field == field and err.value.row == 0 and "KBOS_1_100.csv" in str(err.value)


def test_bad_rows_dropped_and_counted(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    good = [row_text(*r) for r in track(1, range(6))]
    bad = [
        row_text(6, 1, float("nan"), 0, "[ORG]", 0.1, 0.0),     # NaN speed
        row_text(7, 1, 10.0, 5, "[ORG]", 0.1, 0.0),             # unknown Type
        row_text(8, 1, 10.0, 0, "[XXX]", 0.1, 0.0),             # bad Interp
        row_text(9, 1, 2000.0, 0, "[ORG]", 0.1, 0.0),           # absurd speed
        "10,1,100.0,abc,90.0,42.36,-71.0,1.0,0.5,0.0,[ORG],0.1,0.0",  # non-numeric
        row_text(5, 1, 10.0, 0, "[ORG]", 0.1, 0.0),             # duplicate (5, 1)
        row_text(3, 1, 10.0, 0, "[ORG]", 0.1, 0.0),             # goes backwards
        "11,1,100.0",                                          # short row
        row_text(12, 1, 10.0, 0, "[ORG]", 0.1, 0.0).replace("42.36", "95.0"),  # |Lat| > 90
    ]
    path = tmp_path / "KBOS_1_100.csv"
    path.write_text(HEADER + "\n" + "\n".join(good + bad) + "\n")
    tf = read_track_file(path, LIMITS)
    assert tf.num_rows == 6 and tf.frames.tolist() == [0, 1, 2, 3, 4, 5]
    assert tf.dropped == {"field_count": 1, "non_numeric": 1, "non_finite": 1, "lat_range": 1, "speed_range": 1,
                          "bad_type": 1, "bad_interp": 1, "duplicate": 1, "non_monotonic": 1}
    assert "row 7" in caplog.text and "'Speed'" in caplog.text  # first NaN row number and field


def test_no_valid_rows_raises(tmp_path: Path) -> None:
    path = tmp_path / "KBOS_1_100.csv"
    path.write_text(HEADER + "\n" + row_text(0, 1, -5.0, 0, "[ORG]", 0, 0) + "\n")
    with pytest.raises(DescentInputError, match="no valid data rows"):
        read_track_file(path, LIMITS)

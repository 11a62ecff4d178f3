"""Bad map input raises DescentInputError naming the file (and row/field where it applies)."""

import gzip
import subprocess
import sys
import json

import pytest

from descent_pyg.core.errors import DescentInputError
from descent_pyg.maps.airfield import load_airfield
from descent_pyg.maps.osm import read_osm, shipped_map_path

NODE = '<node id="{id}" lat="{lat}" lon="-71.0"><tag k="node_type" v="4" /></node>'


def test_missing_file(tmp_path):
    with pytest.raises(DescentInputError, match="nope.osm.gz.*not found"):
        read_osm(tmp_path / "nope.osm.gz")


def test_truncated_gzip(tmp_path):
    data = shipped_map_path("KMSY").read_bytes()
    bad = tmp_path / "trunc.osm.gz"
    bad.write_bytes(data[: len(data) // 2])
    with pytest.raises(DescentInputError, match="trunc.osm.gz"):
        read_osm(bad)


def test_garbage_xml(tmp_path):
    bad = tmp_path / "garbage.osm.gz"
    bad.write_bytes(gzip.compress(b"<osm><node id='1' <<<"))
    with pytest.raises(DescentInputError, match="garbage.osm.gz.*malformed XML"):
        read_osm(bad)


def test_nan_and_out_of_range(tmp_path):
    for lat, word in (("nan", "NaN"), ("95.0", "out of range")):
        path = tmp_path / "bad.osm"
        nodes = NODE.format(id=1, lat="42.0") + NODE.format(id=2, lat=lat)
        path.write_text(f'<osm>{nodes}<way id="1"><nd ref="1" /><nd ref="2" /></way></osm>')
        with pytest.raises(DescentInputError, match=f"bad.osm, row 2, field 'lat'.*{word}"):
            read_osm(path)


def test_number_spellings_python_would_read_are_refused(tmp_path):
    """``float()`` reads ``1_80.0`` as 180 and Arabic-Indic digits as 12: the reader refuses them, naming the
    node row and field; plain spellings (exponent, blanks, sign) still load."""
    for lat in ("4_2.0", "\u0664\u0662.0", "\uff14\uff12.0"):
        path = tmp_path / "spelling.osm"
        nodes = NODE.format(id=1, lat="42.0") + NODE.format(id=2, lat=lat)
        path.write_text(f'<osm>{nodes}<way id="1"><nd ref="1" /><nd ref="2" /></way></osm>', encoding="utf-8")
        with pytest.raises(DescentInputError, match="spelling.osm, row 2, field 'lat'.*not a plain decimal"):
            read_osm(path)
    path = tmp_path / "plain.osm"
    nodes = NODE.format(id=1, lat="4.2e+01") + NODE.format(id=2, lat=" +42.001")
    path.write_text(f'<osm>{nodes}<way id="1"><nd ref="1" /><nd ref="2" /></way></osm>')
    read_osm(path)


@pytest.mark.parametrize("field, node, ref", [
    ("id", NODE.format(id="1_000", lat="42.0"), "1000"),
    ("lon", '<node id="1000" lat="42.0" lon="-7_1.0"><tag k="node_type" v="4" /></node>', "1000"),
    ("node_type", '<node id="1000" lat="42.0" lon="-71.0"><tag k="node_type" v="1_0" /></node>', "1000"),
    ("nd ref", NODE.format(id=1000, lat="42.0"), "1_000"),
    ("nd ref", NODE.format(id=1000, lat="42.0"), "\u0661\u0660\u0660\u0660"),
])
def test_underscored_or_non_ascii_numbers_are_refused_in_every_numeric_field(tmp_path, field, node, ref):
    path = tmp_path / "digits.osm"
    way = f'<way id="1"><nd ref="2" /><nd ref="{ref}" /></way>'
    path.write_text(f'<osm>{NODE.format(id=2, lat="42.0")}{node}{way}</osm>', encoding="utf-8")
    with pytest.raises(DescentInputError, match="not a plain decimal") as info:
        read_osm(path)
    assert info.value.field == field and info.value.file == str(path) and info.value.row in (1, 2)


def test_unknown_node_ref(tmp_path):
    path = tmp_path / "ref.osm"
    path.write_text(f'<osm>{NODE.format(id=1, lat="42.0")}<way id="1"><nd ref="1" /><nd ref="7" /></way></osm>')
    with pytest.raises(DescentInputError, match="ref.osm, row 1.*unknown node id 7"):
        read_osm(path)


def test_unknown_airport():
    with pytest.raises(DescentInputError, match="unknown airport 'XXXX'"):
        load_airfield("XXXX", use_cache=False)


def test_cli_stats_json(tmp_path):
    cmd = [sys.executable, "-m", "descent_pyg.cli.main", "maps", "stats", "--airport", "KSFO", "--json",
           "--cache-dir", str(tmp_path)]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=True)
    lines = [ln for ln in out.stdout.splitlines() if ln.strip()]
    assert len(lines) == 1
    st = json.loads(lines[0])
    assert st["airport"] == "KSFO" and st["num_runways"] == 4 and st["cached"] is False
    assert set(st["by_type"]) == {"taxiway", "runway", "hold_line"} and st["num_succ_edges"] > 0
    assert st["repairs"]["junction_runway_taxiway"] >= 17
    bad = subprocess.run([sys.executable, "-m", "descent_pyg.cli.main", "maps", "stats", "--airport", "XXXX"],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "unknown airport" in bad.stderr and "Traceback" not in bad.stderr

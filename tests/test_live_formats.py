"""Input conventions of ``descent live``: traffic, OpenSky and readsb lines, units, ground flags, categories,
timestamp units, auto-detection and the failing field in a rejected line's log."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import pytest

from descent_pyg.core.airports import get_airport
from descent_pyg.live.feed import BadLine, CsvParser
from descent_pyg.live.formats import OpenSkyParser, ReadsbParser, TrafficParser, make_parser, unix_seconds
from descent_pyg.live.session import scan_feed

KMDW = get_airport("KMDW")
LAT, LON = 41.7867, -87.7523
T = 1672574400.25


def _traffic(**kw: object) -> str:
    return json.dumps({"timestamp": T, "icao24": "A1B2C3", "callsign": "SWA12 ", "latitude": LAT, "longitude": LON,
                       "altitude": 250.0, "groundspeed": 120.0, "track": 95.0, "onground": False, "category": "A3", **kw})


def _opensky(**kw: object) -> str:
    return json.dumps({"icao24": "a1b2c3", "callsign": "SWA12   ", "time_position": T, "last_contact": T + 1,
                       "longitude": LON, "latitude": LAT, "baro_altitude": 76.2, "on_ground": False, "velocity": 61.7333,
                       "true_track": 95.0, "category": 4, **kw})


def _readsb(**kw: object) -> str:
    return json.dumps({"now": T + 0.75, "hex": "a1b2c3", "flight": "SWA12   ", "alt_baro": 250, "gs": 120.0,
                       "track": 95.0, "lat": LAT, "lon": LON, "seen_pos": 0.75, "category": "A3", **kw})


def test_the_three_conventions_give_the_same_report() -> None:
    reps = [TrafficParser(KMDW).parse(_traffic(), 1), OpenSkyParser(KMDW).parse(_opensky(), 1),
            ReadsbParser(KMDW).parse(_readsb(), 1)]
    for rep in reps:
        assert rep.t == pytest.approx(T) and rep.agent == 0xA1B2C3 and rep.icao24 == "a1b2c3"
        assert rep.callsign == "SWA12" and rep.type_code == 0 and rep.has_velocity
        assert rep.alt_ft == pytest.approx(250.0, abs=0.01) and rep.speed_kt == pytest.approx(120.0, abs=0.01)
        assert rep.heading_deg == pytest.approx(95.0)


def test_ground_flags_and_vehicle_categories() -> None:
    on_ground = OpenSkyParser(KMDW).parse(_opensky(baro_altitude=None, on_ground=True, category=18), 1)
    assert on_ground.alt_ft == 0.0 and on_ground.type_code == 1  # OpenSky 18: surface service vehicle
    assert OpenSkyParser(KMDW).parse(_opensky(category=17), 1).type_code == 1
    assert OpenSkyParser(KMDW).parse(_opensky(category=19), 1).type_code == 2  # an obstacle: unknown type
    rd = ReadsbParser(KMDW).parse(_readsb(alt_baro="ground", category="C1", gs=None, track=None), 1)
    assert rd.alt_ft == 0.0 and rd.type_code == 1 and rd.speed_kt == 0.0 and not rd.has_velocity
    tr = TrafficParser(KMDW).parse(_traffic(altitude=None, onground=True, category="C2"), 1)
    assert tr.alt_ft == 0.0 and tr.type_code == 1
    with pytest.raises(BadLine, match="field altitude"):  # airborne without an altitude
        TrafficParser(KMDW).parse(_traffic(altitude=None), 1)


@pytest.mark.parametrize("value", [T, T * 1e3, T * 1e6, T * 1e9, "2023-01-01T12:00:00.25Z", "2023-01-01 12:00:00.25"])
def test_timestamp_units(value: object) -> None:
    assert unix_seconds(value, "timestamp") == pytest.approx(T, abs=1e-3)


def test_auto_detection_by_keys(tmp_path: Path) -> None:
    for text, name in ((_traffic(), "traffic"), (_opensky(), "opensky"), (_readsb(), "readsb")):
        parser = make_parser("auto", text, KMDW)
        assert parser.parse(text, 1).agent == 0xA1B2C3 and parser.name == name
    header = "Frame,ID,Altitude,Speed,Heading,Lat,Lon,Range,Bearing,Type,Interp,x,y"
    assert isinstance(make_parser("auto", header, KMDW), CsvParser)
    assert make_parser("csv", header, KMDW, csv_start=1000.0).base == 1000.0
    assert make_parser("adsb", _traffic(), KMDW).name == "traffic"


@pytest.mark.parametrize("parser,line,kind,field", [
    (ReadsbParser, _readsb(lat=None), "malformed", "field lat: missing"),
    (ReadsbParser, _readsb(hex="zz"), "unknown_agent", "field hex"),
    (OpenSkyParser, _opensky(velocity="fast"), "malformed", "field velocity"),
    (OpenSkyParser, _opensky(time_position=None, last_contact=None), "malformed", "field time_position: missing"),
    (TrafficParser, _traffic(timestamp="yesterday"), "malformed", "field timestamp"),
    (TrafficParser, _traffic(latitude=95.0), "out_of_range", "latitude"),
])
def test_a_rejected_line_names_its_field(parser: type, line: str, kind: str, field: str) -> None:
    with pytest.raises(BadLine) as exc:
        parser(KMDW).parse(line, 1)
    assert exc.value.kind == kind and field in exc.value.detail


def test_the_log_says_which_field_failed(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    feed = tmp_path / "readsb.jsonl"
    lines = [_readsb(gs=0.0), _readsb(now=T + 1.75, lat="north", gs=0.0), _readsb(now=T + 2.75, gs=0.0)]
    feed.write_text("\n".join(lines) + "\n")
    with caplog.at_level(logging.WARNING, logger="descent_pyg.live.feed"):
        loop = scan_feed(feed, "KMDW")
    assert loop.stats.accepted == 2 and loop.stats.total == {"malformed": 1}
    assert any("first at line 2 (field lat: not a number" in r.message for r in caplog.records)

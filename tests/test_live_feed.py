"""Feed parsers, 1 Hz tracks and the bad-input ledger of ``descent live`` (no model)."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import pytest

from descent_pyg.core.airports import get_airport
from descent_pyg.core.errors import DescentInputError
from descent_pyg.live.feed import BadLine, CsvParser
from descent_pyg.live.formats import TrafficParser
from descent_pyg.live.session import scan_feed
from descent_pyg.live.tracks import TrackStore
from descent_pyg.reliability.feed_fuzz import FeedOracleError, check_feed

from test_live_fixtures import csv_head, live_root  # noqa: F401

KMDW = get_airport("KMDW")


def _adsb(t: float, code: str = "a1b2c3", lat: float = 41.7867, lon: float = -87.7523, **kw: object) -> str:
    return json.dumps({"timestamp": t, "icao24": code, "latitude": lat, "longitude": lon, "altitude": 0.0,
                       "groundspeed": 10.0, "track": 90.0, "onground": True, **kw})


def test_adsb_parser_units_and_kinds() -> None:
    p = TrafficParser(KMDW)
    rep = p.parse(_adsb(1672574400123, category="C2"), 1)  # milliseconds
    assert rep.t == pytest.approx(1672574400.123) and rep.agent == 0xA1B2C3 and rep.type_code == 1
    for line, kind in ((_adsb(1.0, code="xyz!"), "unknown_agent"), ("{not json", "malformed"), ("[1, 2]", "malformed"),
                       (_adsb(1.0, lat=95.0), "out_of_range"), (_adsb(1.0, altitude=1e6, onground=False), "above_ceiling"),
                       (json.dumps({"timestamp": 1, "icao24": "abc"}), "malformed"), (_adsb(1.0, groundspeed="fast"), "malformed")):
        with pytest.raises(BadLine) as exc:
            p.parse(line, 2)
        assert exc.value.kind == kind, line


def test_tracks_resample_average_and_interpolate() -> None:
    store = TrackStore(KMDW, (0.0, 2620.0), hist_len=4, smooth=False)
    p = TrafficParser(KMDW)
    for t, lon in ((100.2, -87.7520), (100.7, -87.7522), (103.0, -87.7526)):  # two reports in second 100, gap 101-102
        store.add(p.parse(_adsb(t, lon=lon), 1))
    with pytest.raises(BadLine, match="duplicate"):
        store.add(p.parse(_adsb(103.0, lon=-87.7526), 2))
    with pytest.raises(BadLine, match="out_of_order"):
        store.add(p.parse(_adsb(102.5), 3))
    win = store.window(103)
    assert win.org.tolist() == [[True, False, False, True]]
    lon = win.seq[0, :, 3]
    assert lon[0] == pytest.approx(-87.7521) and lon[3] == pytest.approx(-87.7526)
    assert lon[1] == pytest.approx(-87.7521 + (-87.7526 + 87.7521) / 3)  # linear in time
    store.expire(103 + int(store.silence_s) + 1)
    assert not store.tracks and store.dropped_silent == 1


def test_damaged_csv_feed_is_counted_not_fatal(tmp_path: Path, live_root: Path, caplog: pytest.LogCaptureFixture) -> None:  # noqa: F811
    text = csv_head(live_root, 90)
    lines = text.splitlines()
    body = lines[1:]
    body[5], body[40] = body[40], body[5]  # out of order
    body.insert(80, body[79])  # duplicate
    body.insert(30, "garbage,,,")
    body.insert(31, "\x00\x01binary\r")
    body[50] = body[50].replace("[ORG]", "[XXX]")
    feed = tmp_path / "KMDW_1_1672574400.csv"
    feed.write_bytes(("\n".join([lines[0]] + body) + "\n").encode() + lines[-1][: len(lines[-1]) // 2].encode())
    with caplog.at_level(logging.WARNING, logger="descent_pyg.live.feed"):
        loop = scan_feed(feed, "KMDW")
    bad = loop.stats.total
    assert bad["malformed"] == 2 and bad["duplicate"] >= 1 and bad["out_of_order"] >= 1 and bad["out_of_range"] == 1
    assert bad["truncated"] == 1
    check_feed(loop, feed.read_bytes())
    assert any("malformed line(s)" in r.message and "first at line 32" in r.message for r in caplog.records)


def test_oracle_catches_lost_lines(tmp_path: Path, live_root: Path) -> None:  # noqa: F811
    feed = tmp_path / "f.csv"
    feed.write_text(csv_head(live_root, 20))
    loop = scan_feed(feed, "KMDW")
    check_feed(loop, feed.read_bytes())
    loop.stats.accepted -= 1
    with pytest.raises(FeedOracleError):
        check_feed(loop, feed.read_bytes())


def test_feed_without_any_report_is_refused(tmp_path: Path) -> None:
    feed = tmp_path / "empty.jsonl"
    feed.write_text("{}\nnot json\n")
    with pytest.raises(DescentInputError, match=str(feed)):
        scan_feed(feed, "KMDW")


def test_fuzz_feed_kinds(tmp_path: Path) -> None:
    from descent_pyg.reliability.fuzz import fuzz
    from descent_pyg.reliability.seeds import make_seed_files

    seeds = make_seed_files(tmp_path / "seeds", seed=1)
    report = fuzz(seeds, tmp_path / "cases", 160, seed=1, kinds=("feed_csv", "feed_adsb"))
    assert report.failures == [], report.failures[:2]
    outcomes = {(k, o) for k, _, o in report.outcomes}
    assert {("feed_csv", "loaded"), ("feed_csv", "error"), ("feed_adsb", "loaded"), ("feed_adsb", "error")} <= outcomes


def test_csv_header_is_required_first(tmp_path: Path) -> None:
    p = CsvParser(KMDW, tmp_path / "KMDW_1_1672574400.csv")
    with pytest.raises(BadLine, match="bad_header"):
        p.parse("a,b,c", 1)
    assert p.base == 1672574400

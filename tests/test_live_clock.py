"""The live loop's clock: watermark with allowed lateness, time plausibility, resynchronisation, real-time pace,
every line counted once (no model: the feed and tracks logic directly)."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Dict, List, Sequence, Tuple

import numpy as np
import pytest

from descent_pyg.core.airports import get_airport
from descent_pyg.live.config import LiveConfig
from descent_pyg.live.loop import LiveLoop
from descent_pyg.live.source import LineSource
from descent_pyg.live.tracks import TrackStore, Window
from descent_pyg.reliability.feed_fuzz import check_feed

KMDW = get_airport("KMDW")
T0 = 1672574400
LAT, LON = 41.7827, -87.7523  # 445 m south of the reference point: room to move north inside the fence
M_PER_DEG = 111_320.0


def line(t: float, code: str, north_m: float = 0.0, speed_kt: float = 0.0, **kw: object) -> str:
    """A report of an agent ``north_m`` north of a point inside the KMDW fence, heading north."""
    return json.dumps({"timestamp": t, "icao24": code, "latitude": LAT + north_m / M_PER_DEG, "longitude": LON,
                       "altitude": 0.0, "groundspeed": speed_kt, "track": 0.0, "onground": True, **kw})


def moving(code: str, seconds: Sequence[float], speed_mps: float = 10.0, offset_m: float = 0.0) -> List[Tuple[float, str]]:
    return [(t, line(t, code, offset_m + speed_mps * (t - T0), speed_mps * 3600 / 1852)) for t in seconds]


def run(lines: Sequence[str], tmp_path: Path, realtime: bool = False, **cfg: float) -> Tuple[LiveLoop, Dict[int, Window]]:
    feed = tmp_path / "feed.jsonl"
    feed.write_text("\n".join(lines) + "\n")
    wins: Dict[int, Window] = {}
    store = TrackStore(KMDW, (0.0, 2620.0), hist_len=10)
    loop = LiveLoop(KMDW, store, None, lambda w, p: wins.setdefault(w.t, w), realtime=realtime, live=LiveConfig(**cfg))
    loop.run(LineSource(str(feed)))
    check_feed(loop, feed.read_bytes())  # every non-blank line: accepted or a counted bad line
    return loop, wins


def interleaved(n_agents: int, seconds: int, spread_s: float, seed: int = 0) -> List[str]:
    """1 Hz reports of ``n_agents`` delivered up to ``spread_s`` out of time order across agents (each agent's own
    reports in order)."""
    rng = np.random.default_rng(seed)
    keyed = []
    for a in range(n_agents):
        for t, text in moving(f"a0000{a}", [T0 + s for s in range(seconds)], offset_m=30.0 * a):
            keyed.append((t + rng.uniform(-spread_s, spread_s), a, text))
    return reorder_per_agent([text for _, _, text in sorted(keyed)])


def reorder_per_agent(lines: List[str]) -> List[str]:
    """Keep the interleaving across agents but each agent's own reports in time order."""
    by_agent: Dict[str, List[str]] = {}
    for text in lines:
        by_agent.setdefault(json.loads(text)["icao24"], []).append(text)
    for code in by_agent:
        by_agent[code].sort(key=lambda x: json.loads(x)["timestamp"])
    cursor = {code: 0 for code in by_agent}
    out = []
    for text in lines:
        code = json.loads(text)["icao24"]
        out.append(by_agent[code][cursor[code]])
        cursor[code] += 1
    return out


def test_reports_within_the_lag_are_kept(tmp_path: Path) -> None:
    lines = interleaved(6, 40, 0.5)
    loop, wins = run(lines, tmp_path)
    assert loop.stats.accepted == len(lines) and not loop.stats.total  # nothing late, nothing out of order
    assert sorted(wins) == list(range(T0, T0 + 40))
    ref, ref_wins = run(sorted(lines, key=lambda x: json.loads(x)["timestamp"]), tmp_path)
    for t in wins:
        assert np.array_equal(wins[t].seq, ref_wins[t].seq, equal_nan=True), t  # the same tracks as in time order


def test_later_reports_are_counted_late_and_agent_order_is_checked(tmp_path: Path) -> None:
    lines = [text for _, text in moving("aaaaaa", [T0 + s for s in range(20)])]
    lines.insert(15, line(T0 + 5, "bbbbbb"))  # ~10 s behind the clock: its second is closed
    lines.insert(6, lines[3])  # agent aaaaaa's report of T0+3 again after T0+5 (its second still open): own order
    loop, _ = run(lines, tmp_path)
    assert loop.stats.total == {"late": 1, "out_of_order": 1}
    assert loop.stats.accepted == 20


def test_the_lag_is_configurable(tmp_path: Path) -> None:
    lines = interleaved(4, 30, 1.5, seed=1)
    strict, _ = run(lines, tmp_path, lag_s=0.0)
    loose, _ = run(lines, tmp_path, lag_s=3.0)
    assert strict.stats.total.get("late", 0) > 0 and loose.stats.accepted == len(lines)


def test_a_timestamp_far_off_is_rejected_alone(tmp_path: Path) -> None:
    good = [text for _, text in sorted(moving("aaaaaa", [T0 + s for s in range(30)]) +
                                       moving("bbbbbb", [T0 + s for s in range(30)], offset_m=80.0))]
    _, ref = run(good, tmp_path)
    for bad_t in (T0 + 15 + 3600, T0 + 15 - 3600):
        lines = list(good)
        lines.insert(30, line(bad_t, "aaaaaa", 150.0, 19.4))
        loop, wins = run(lines, tmp_path)
        assert loop.stats.total == {"implausible_time": 1} and loop.stats.accepted == len(good)
        assert sorted(wins) == sorted(ref)  # the clock never moved
        for t in ref:
            assert np.array_equal(wins[t].seq, ref[t].seq, equal_nan=True)


def test_a_bad_first_timestamp_does_not_set_the_clock(tmp_path: Path) -> None:
    lines = [line(T0 + 7200, "cccccc")] + [text for _, text in moving("aaaaaa", [T0 + s for s in range(10)])]
    loop, wins = run(lines, tmp_path)
    assert loop.stats.total == {"implausible_time": 1} and sorted(wins) == list(range(T0, T0 + 10))


def test_the_clock_follows_a_feed_that_really_jumped(tmp_path: Path) -> None:
    """After an outage every report is far from the clock: ``resync_reports`` agreeing in a row move it."""
    before = [text for _, text in moving("aaaaaa", [T0 + s for s in range(10)])]
    after = [text for _, text in moving("aaaaaa", [T0 + 600 + s for s in range(20)], offset_m=-6000.0)]
    loop, wins = run(before + after, tmp_path, resync_reports=5)
    assert loop.stats.accepted == 30 and not loop.stats.total and loop.clock.resyncs == 1
    assert T0 + 610 in wins


def test_realtime_pace_replays_at_the_feeds_pace(tmp_path: Path) -> None:
    lines = [text for _, text in sorted(moving("aaaaaa", [T0 + s for s in range(4)]) +
                                        moving("bbbbbb", [T0 + s + 0.5 for s in range(4)], offset_m=90.0))]
    start = time.monotonic()
    loop, wins = run(lines, tmp_path, realtime=True, lag_s=0.5)
    assert time.monotonic() - start >= 2.5  # paced by the timestamps, not read at once
    assert loop.stats.accepted == len(lines) and not loop.stats.total and T0 + 3 in wins


def test_summary_without_ticks_is_json(tmp_path: Path) -> None:
    feed = tmp_path / "feed.jsonl"
    feed.write_text("not json\n")
    loop = LiveLoop(KMDW, TrackStore(KMDW, (0.0, 2620.0), 10), None, None)
    summary = loop.run(LineSource(str(feed)))
    text = json.dumps(summary, allow_nan=False)
    assert json.loads(text)["ticks"] == 0 and summary["tick_median_s"] is None


@pytest.mark.parametrize("scale", [1e3, 1e6])
def test_ms_and_us_timestamps_give_the_same_tracks(tmp_path: Path, scale: float) -> None:
    lines = [text for _, text in moving("aaaaaa", [T0 + s for s in range(12)])]
    _, ref = run(lines, tmp_path)
    scaled = [json.dumps({**json.loads(x), "timestamp": int(json.loads(x)["timestamp"] * scale)}) for x in lines]
    _, wins = run(scaled, tmp_path)
    assert sorted(wins) == sorted(ref) and all(np.allclose(wins[t].seq, ref[t].seq, equal_nan=True) for t in ref)

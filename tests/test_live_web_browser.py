"""The live display in headless Chromium: a replay of an error-injected simulated root through ``descent live
--follow --serve`` (airfield drawn, the page's agents are the feed's at each tick, an injected incursion's alert in the panel
while open and gone after it closes, a screenshot), and 40 agents in-process (update time per tick measured in the
page; hostile callsigns stay text; clicking an agent shows it).

Needs Debian's ``chromium`` and ``chromium-driver`` and the ``selenium`` package (``pip install -e ".[test]"``);
without them the tests fail and say what to install. ``DESCENT_DISPLAY_SCREENSHOT=path.png`` also copies the
replay's screenshot there.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import shutil
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable, Dict, List

import pytest
import torch

from descent_pyg.live.tracks import DEFAULT_SILENCE_S
from test_live_fixtures import TINY, live_ckpt, live_root  # noqa: F401

CHROME_ARGS = ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
               "--disable-background-networking", "--disable-component-update", "--disable-sync",
               "--disable-dev-shm-usage", "--window-size=1400,900")
INSTALL_HINT = "apt-get update && apt-get install -y chromium chromium-driver; pip install -e '.[test]'"
HOSTILE = '<img src=x onerror="window.__pwned=1"><script>window.__pwned=2</script>'
ENV = {**os.environ, "OMP_NUM_THREADS": "1"}


@pytest.fixture(scope="module")
def browser(tmp_path_factory: pytest.TempPathFactory):
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        pytest.fail(f"the display test needs selenium ({INSTALL_HINT})")
    binary, driver = shutil.which("chromium"), shutil.which("chromedriver")
    if binary is None or driver is None:
        pytest.fail(f"the display test needs Chromium and chromedriver on PATH, found chromium={binary}, "
                    f"chromedriver={driver} ({INSTALL_HINT})")
    opts = webdriver.ChromeOptions()
    opts.binary_location = binary
    for arg in CHROME_ARGS + (f"--user-data-dir={tmp_path_factory.mktemp('chrome')}",):
        opts.add_argument(arg)
    try:
        drv = webdriver.Chrome(service=Service(driver), options=opts)
    except Exception as exc:  # noqa: BLE001 (selenium raises several kinds; the message says what happened)
        pytest.fail(f"Chromium did not start through chromedriver ({type(exc).__name__}: {str(exc)[:300]})")
    drv.set_page_load_timeout(120)
    drv.set_script_timeout(60)
    try:
        yield drv
    finally:
        drv.quit()


def _wait(what: str, check: Callable[[], object], timeout: float, detail: Callable[[], str] = lambda: "") -> object:
    deadline = time.time() + timeout
    while time.time() < deadline:
        got = check()
        if got:
            return got
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}. {detail()}")


def _open_page(browser, url: str) -> int:
    browser.get(url)
    return int(_wait("the airfield to be drawn", lambda: browser.execute_script(
        "return Number(document.getElementById('map').dataset.airfieldSegments || 0)"), 60))


def _page(browser) -> Dict:
    return browser.execute_script(
        "const rows = [...document.querySelectorAll('#alert-rows tr')].map(r => [Number(r.dataset.alertId), r.dataset.state]);"
        "const g = [...document.querySelectorAll('#traffic g.agent')];"
        "return {tick: Number(document.getElementById('map').dataset.tick || 0), alerts: rows,"
        " agents: g.map(x => Number(x.dataset.agentId)), with_modes: g.filter(x => x.dataset.modes !== '0')"
        ".map(x => Number(x.dataset.agentId))};")


def _untrained(root: Path, path: Path) -> Path:
    from descent_pyg.core.config import Config
    from descent_pyg.training.checkpoints import save_checkpoint
    from descent_pyg.training.run import build_model

    torch.manual_seed(0)
    cfg = Config.from_dict({**TINY, "data": {**TINY["data"], "data_root": str(root)}})
    save_checkpoint(path, {"model": build_model(cfg).state_dict(), "config": cfg.to_dict(), "epoch": 0, "metrics": {}})
    return path


def _replay_window(root: Path) -> tuple:
    """The CSV rows by Frame around the root's first injected incursion whose two agents the tracks show on the
    runway together (a conflict the alerts are for): ``(header, {frame: lines}, base, event)``."""
    from descent_pyg.data.amelia_csv import airport_limits, read_track_file
    from descent_pyg.live.config import LiveConfig
    from descent_pyg.live.events import root_events
    from descent_pyg.live.zones import RunwayZones
    from descent_pyg.maps.airfield import load_airfield

    csv = sorted((root / "raw_trajectories" / "kmdw").glob("*.csv"))[0]
    zones = RunwayZones.from_airfield(load_airfield("KMDW", data_root=root))
    tf = read_track_file(csv, airport_limits(root, "KMDW"))
    found = next(e for e in root_events(root, "KMDW", tf, zones, LiveConfig(), 10)
                 if e.kind == "runway_incursion" and e.source == "both" and e.warnable)
    event = {**found.record(), "t": found.t}
    base = int(csv.stem.split("_")[-1])
    lines = csv.read_text().splitlines()
    first, last = event["t"] - base - 45, event["t"] - base + 40
    frames: Dict[int, List[str]] = {}
    for ln in lines[1:]:
        f = int(ln.split(",", 1)[0])
        if first <= f < last:
            frames.setdefault(f, []).append(ln)
    return lines[0], frames, base, csv.name, event


def _feed_agents(frames: Dict[int, List[str]], frame: int, silence_s: int = int(DEFAULT_SILENCE_S)) -> set:
    """Agents whose newest report at or before ``frame`` is at most ``silence_s`` old (the track store's rule)."""
    return {int(ln.split(",")[1]) for f in range(frame - silence_s, frame + 1) for ln in frames.get(f, ())}


def _alerts_open_at(events: List[Dict], t: int) -> set:
    state: Dict[int, str] = {}
    for ev in events:
        if ev["t"] <= t:
            state[ev["id"]] = ev["event"]
    return {i for i, e in state.items() if e != "close"}


def test_replay_of_an_injected_incursion_in_the_browser(tmp_path: Path, browser) -> None:
    from descent_pyg.sim.errors import ErrorParams
    from descent_pyg.sim.simulate import simulate

    root = tmp_path / "inj"  # what `descent simulate --airport KMDW --hours 1 --seed 5 --inject-errors 0.3` writes
    simulate(["KMDW"], 1, 1, "2023-01-01", 5, root, errors=ErrorParams(0.3, 0.3, missed_hold_p=0.3))
    ckpt = _untrained(root, tmp_path / "untrained.pt")
    header, frames, base, name, event = _replay_window(root)
    out, alerts, err = tmp_path / "p.jsonl", tmp_path / "a.jsonl", tmp_path / "stderr.txt"
    feed = tmp_path / name  # an Amelia file name: feed times are its window start plus Frame
    feed.write_text(header + "\n")
    cmd = [sys.executable, "-m", "descent_pyg.cli.main", "live", "--checkpoint", str(ckpt), "--airport", "KMDW",
           "--data-root", str(root), "--input", str(feed), "--follow", "--out", str(out), "--alerts", str(alerts),
           "--serve", "127.0.0.1:0"]
    with open(err, "w") as err_fh:
        proc = subprocess.Popen(cmd, stderr=err_fh, env=ENV, cwd=tmp_path)
    seen: Dict[int, Dict] = {}
    shot = tmp_path / "live_display.png"
    try:
        log = (lambda: err.read_text()[-3000:])
        url = _wait("the display's address in the log", lambda: re.search(r"live display: (http://\S+)", err.read_text()),
                    600, log).group(1)
        assert url.startswith("http://127.0.0.1:")
        assert _open_page(browser, url) > 1000
        order = sorted(frames)
        for k, f in enumerate(order):
            with open(feed, "a") as fh:  # the followed file grows by one second: second f-1 closes, its tick runs
                fh.write("\n".join(frames[f]) + "\n")
            if k == 0:
                continue
            t = base + order[k - 1]
            seen[t] = _wait(f"the page to show tick {t}", lambda: (lambda s: s if s["tick"] >= t else None)(_page(browser)),
                            120, log)
            if not shot.exists() and t >= event["t"] - 5 and any(st == "open" for _, st in seen[t]["alerts"]):
                browser.save_screenshot(str(shot))
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=300) == 0, log()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    records = [json.loads(ln) for ln in out.read_text().splitlines()]
    alert_events = [json.loads(ln) for ln in alerts.read_text().splitlines()]
    predicted: Dict[int, set] = {}
    for r in records:
        predicted.setdefault(r["t"], set()).add(r["agent"])
    last = max(seen)
    for t, page in seen.items():
        assert page["tick"] == t, f"the page skipped ahead of the stepped feed at {t}"
        assert sorted(page["agents"]) == sorted(_feed_agents(frames, t - base)), f"agents on the page at {t}"
        assert set(page["with_modes"]) == predicted.get(t, set()), f"agents with modes on the page at {t}"
        # shutdown closes the alerts still open at the last tick, after the page's last update
        heard = [e for e in alert_events if e["t"] < last or e["event"] != "close"]
        assert {a for a, st in page["alerts"] if st == "open"} == _alerts_open_at(heard, t), f"open alerts at {t}"
    pair = sorted(event["agents"])
    mine = [e for e in alert_events if e["kind"] == "runway_incursion" and sorted(e["agents"]) == pair]
    assert mine, f"the live process raised no alert for the injected incursion {event} (alerts: {alert_events})"
    aid = mine[0]["id"]
    opened = min(e["t"] for e in mine if e["id"] == aid)
    closed = [e["t"] for e in mine if e["id"] == aid and e["event"] == "close"]
    assert closed and closed[0] + 11 < max(seen), f"the replay ended before alert {aid} closed and faded ({closed})"
    for t, page in seen.items():
        rows = dict(page["alerts"])
        if opened <= t < closed[0]:
            assert rows.get(aid) == "open", f"incursion alert {aid} not shown as open at {t}: {rows}"
        elif t > closed[0] + 10:
            assert aid not in rows, f"incursion alert {aid} still listed at {t}, closed at {closed[0]}"
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    if os.environ.get("DESCENT_DISPLAY_SCREENSHOT"):
        shutil.copyfile(shot, os.environ["DESCENT_DISPLAY_SCREENSHOT"])


def test_forty_agents_update_time_hostile_callsign_and_click(browser, live_root: Path, live_ckpt: Path) -> None:  # noqa: F811
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    from descent_pyg.live.bench import pooled_window, recorded_windows
    from descent_pyg.live.output import prediction_records
    from descent_pyg.live.runtime import MODEL_NAME, load_runtime
    from descent_pyg.live.web.display import open_display

    rt = load_runtime(live_ckpt, "KMDW", live_root, threads=1)
    win, _ = pooled_window(recorded_windows(live_root, "KMDW", rt.cfg.scenes.hist_len, 900), 40, rt.cfg.scenes.min_valid_points)
    records = list(prediction_records(rt.runner().run(win)[MODEL_NAME], rt.airport.frame, rt.icao))
    assert win.num_agents == 40 and len(records) == 40
    for rec in records:
        rec["callsign"] = HOSTILE
    display = open_display("127.0.0.1:0", rt.airfield, rt.live)
    try:
        _open_page(browser, display.url)
        for i in range(30):
            t = win.t + i
            display(dataclasses.replace(win, t=t), records, [])
            _wait(f"tick {t} on the page", lambda: _page(browser)["tick"] >= t, 30)
        ms = browser.execute_script("return window.descentDisplay.updateMs.slice()")
        labels = browser.execute_script("return [...document.querySelectorAll('#traffic g.agent text.label')].map(e => e.textContent)")
        assert len(labels) == 40 and set(labels) == {HOSTILE}, labels[:3]
        assert browser.execute_script("return window.__pwned === undefined && document.querySelectorAll('img, script:not([src])').length === 0")
        body = browser.find_element(By.CSS_SELECTOR, f"#traffic g.agent[data-agent-id='{records[0]['agent']}'] .body")
        ActionChains(browser).move_to_element(body).click().perform()
        info = _wait("the clicked agent's details", lambda: browser.execute_script(
            "const i = document.getElementById('agent-info'); return i.dataset.agentId ? [Number(i.dataset.agentId),"
            " [...i.querySelectorAll('dd')].map(d => d.textContent)] : null"), 10)
        clicked = next(r for r in records if r["agent"] == info[0])
        assert info[1][0] == str(clicked["agent"]) and info[1][1] == HOSTILE and info[1][2] == clicked["type"]
        assert info[1][5] == str(len(clicked["modes"]))
    finally:
        display.close()
    p95 = sorted(ms)[int(0.95 * (len(ms) - 1))]
    print(f"\nlive display, 40 agents: page update median {statistics.median(ms):.1f} ms, p95 {p95:.1f} ms, "
          f"max {max(ms):.1f} ms over {len(ms)} ticks")
    assert len(ms) >= 30 and p95 <= 100.0, f"page update times (ms): {ms}"

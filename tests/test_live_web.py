"""The live display's server without a browser: only its own files, localhost by default, a stalled client never
stalls publishing, snapshots of ticks and alerts, the airfield drawn from the shipped map's segment graph."""

from __future__ import annotations

import http.client
import json
import socket
import time
from typing import Tuple

import numpy as np
import pytest

from descent_pyg.core import keys as K
from descent_pyg.core.errors import DescentInputError
from descent_pyg.live.tracks import Window
from descent_pyg.live.web.display import WebDisplay, parse_address
from descent_pyg.live.web.hub import QUEUE_LEN
from descent_pyg.live.web.server import WRITE_TIMEOUT_S
from descent_pyg.live.web.ticks import CLOSED_KEEP_S, TickSnapshots

AIRFIELD = {"icao": "TEST", "segments": {"taxiway": [], "runway": [], "hold_line": []}, "runways": [], "hold_lines": [],
            "bounds": [[0, 0], [1, 1]]}


@pytest.fixture()
def display() -> WebDisplay:
    d = WebDisplay("127.0.0.1:0", AIRFIELD).start()
    try:
        yield d
    finally:
        d.close()


def _raw(port: int, path: str, host: str = "127.0.0.1") -> Tuple[int, bytes]:
    """Status and body of ``GET path`` sent byte for byte (no client-side normalisation of ``..``)."""
    with socket.create_connection(("127.0.0.1", port), timeout=10) as s:
        s.sendall(f"GET {path} HTTP/1.1\r\nHost: {host}:{port}\r\nConnection: close\r\n\r\n".encode())
        data = b""
        while chunk := s.recv(65536):
            data += chunk
    head, _, body = data.partition(b"\r\n\r\n")
    return int(head.split()[1]), body


def test_parse_address_defaults_to_localhost() -> None:
    assert parse_address("8765") == ("127.0.0.1", 8765)
    assert parse_address(":8765") == ("127.0.0.1", 8765)
    assert parse_address("0.0.0.0:80") == ("0.0.0.0", 80)
    assert parse_address("[::1]:9000") == ("::1", 9000)
    for bad in ("", "host", "host:99999", "host:-1"):
        with pytest.raises(DescentInputError, match="--serve"):
            parse_address(bad)


def test_serves_only_its_own_files(display: WebDisplay) -> None:
    port = display.server.port
    assert display.server.server_address[0] == "127.0.0.1"
    status, body = _raw(port, "/")
    assert status == 200 and b"/static/display.js" in body
    assert _raw(port, "/static/display.js?v=1")[0] == 200
    assert json.loads(_raw(port, "/airfield.json")[1])["icao"] == "TEST"
    for path in ("/static/../server.py", "/static/%2e%2e/server.py", "/static/..%2fserver.py", "/static/../../../setup.py",
                 "/..%2f..%2fsetup.py", "/static//etc/passwd", "/static/", "/static/../__init__.py", "/etc/passwd",
                 "/static/display.js/../../hub.py", "/static/.%2e/ticks.py", "/server.py"):
        status, body = _raw(port, path)
        assert status == 404 and b"import" not in body, path
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    conn.request("GET", "/static/display.css")
    resp = conn.getresponse()
    resp.read()
    assert "default-src 'none'" in resp.getheader("Content-Security-Policy")
    assert resp.getheader("X-Content-Type-Options") == "nosniff"
    conn.request("POST", "/")
    assert conn.getresponse().status == 501
    conn.close()


def test_loopback_refuses_other_host_names(display: WebDisplay) -> None:
    """A page of another site resolving its name to 127.0.0.1 (DNS rebinding) gets nothing."""
    port = display.server.port
    assert _raw(port, "/airfield.json", host="evil.example")[0] == 403
    assert _raw(port, "/airfield.json", host="localhost")[0] == 200


def _events(port: int) -> http.client.HTTPResponse:
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    conn.request("GET", "/events")
    resp = conn.getresponse()
    assert resp.status == 200 and resp.getheader("Content-Type") == "text/event-stream"
    return resp


def _next_event(resp: http.client.HTTPResponse) -> bytes:
    while True:
        line = resp.fp.readline()
        if line.startswith(b"data: "):
            return line[len(b"data: "):].strip()


def test_a_client_that_never_reads_never_stalls_publishing(display: WebDisplay) -> None:
    port = display.server.port
    stuck = socket.create_connection(("127.0.0.1", port), timeout=10)
    stuck.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    stuck.sendall(f"GET /events HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n\r\n".encode())
    deadline = time.time() + 10
    while display.hub.num_clients < 1 and time.time() < deadline:
        time.sleep(0.01)
    assert display.hub.num_clients == 1
    pad = "x" * 200_000
    items = [json.dumps({"seq": i, "pad": pad}).encode() for i in range(300)]  # 60 MB, far beyond any socket buffer
    t0 = time.perf_counter()
    for item in items:
        display.hub.publish(item)
    total = time.perf_counter() - t0
    # Had a publish waited for the stuck client, the first would have lasted until its socket timed out and dropped it.
    assert total < WRITE_TIMEOUT_S and display.hub.num_clients == 1, total
    (q,) = list(display.hub._clients)
    assert len(q) <= QUEUE_LEN and q.dropped >= 300 - QUEUE_LEN - 5
    late = _events(port)  # a client that connects now starts from the newest tick
    assert json.loads(_next_event(late))["seq"] == 299
    display.hub.publish(b'{"seq": 300}')
    assert json.loads(_next_event(late))["seq"] == 300
    late.close()
    stuck.close()


def _window(t: int, ids: list, xy_km: np.ndarray) -> Window:
    n, h = len(ids), 3
    seq = np.zeros((n, h, len(K.SEQ_FIELDS)))
    seq[:, :, K.SEQ_X], seq[:, :, K.SEQ_Y] = xy_km[:, None, 0], xy_km[:, None, 1]
    seq[:, :, K.SEQ_SPEED], seq[:, :, K.SEQ_HEADING] = 12.0, 90.0
    return Window(t, np.array(ids), np.array([0, 1][:n]), seq, np.ones((n, h), bool), np.ones((n, h), bool))


def test_snapshots_carry_agents_modes_and_alert_lifecycle() -> None:
    snaps = TickSnapshots()
    rec = {"agent": 7, "callsign": "<b>x</b>", "modes": [{"p": 0.7, "x_m": [1.0, 2.0], "y_m": [3.0, 4.0]},
                                                        {"p": 0.3, "x_m": [1.0, 1.5], "y_m": [3.0, 3.5]}]}
    opened = {"event": "open", "id": 1, "kind": "runway_incursion", "agents": [7, 9], "runway": "04R/22L", "t": 100,
              "t_conflict": 108, "probability": 0.9, "x_m": 5.0, "y_m": 6.0, "stage": "warning"}
    s = snaps.snapshot(_window(100, [7, 9], np.array([[0.1, 0.2], [0.3, 0.4]])), [rec], [opened])
    a7, a9 = s["agents"]
    assert (a7["id"], a7["x"], a7["y"], a7["type"], a7["callsign"]) == (7, 100.0, 200.0, "aircraft", "<b>x</b>")
    assert a7["modes"][0] == {"p": 0.7, "xy": [[1.0, 3.0], [2.0, 4.0]]} and a9["modes"] == [] and "callsign" not in a9
    (al,) = s["alerts"]
    assert (al["state"], al["lead_s"], al["stage"], al["x"]) == ("open", 8, "warning", 5.0)
    s = snaps.snapshot(_window(103, [7], np.array([[0.15, 0.2]])), [], [])
    assert s["agents"][0]["track"] == [[100.0, 200.0], [150.0, 200.0]] and s["alerts"][0]["lead_s"] == 5
    s = snaps.snapshot(_window(104, [7], np.array([[0.15, 0.2]])), [], [{**opened, "event": "close", "t": 104}])
    assert s["alerts"][0]["state"] == "closed" and s["alerts"][0]["closed_t"] == 104
    assert snaps.snapshot(_window(104 + CLOSED_KEEP_S, [7], np.array([[0.1, 0.2]])), [], [])["alerts"]
    assert snaps.snapshot(_window(105 + CLOSED_KEEP_S, [7], np.array([[0.1, 0.2]])), [], [])["alerts"] == []
    assert 9 not in snaps.trails  # a departed agent's trail is forgotten


def test_airfield_from_the_model_segment_graph() -> None:
    from descent_pyg.live.config import LiveConfig
    from descent_pyg.live.web.geometry import airfield_geometry
    from descent_pyg.maps.airfield import load_airfield

    af = load_airfield("KMDW")
    geo = airfield_geometry(af, LiveConfig().runway_half_width_m)
    drawn = sum(len(v) for v in geo["segments"].values())
    assert drawn == len(af.segments) // 2 and all(geo["segments"][k] for k in ("taxiway", "runway", "hold_line"))
    labels = {lab["name"] for r in geo["runways"] for lab in r["labels"]}
    assert {r.name for r in af.runways} == {r["name"] for r in geo["runways"]} and {"04R", "22L", "13L", "31R"} <= labels
    assert len(geo["hold_lines"]) == len(af.hold_line_xy)

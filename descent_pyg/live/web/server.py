"""The display's HTTP server (standard library ``http.server``, one thread per connection).

Routes (GET / HEAD only): ``/`` the page, ``/static/<name>`` one of the package's own page files (read
into memory at start; any other name, ``..`` included, is 404), ``/airfield.json``, ``/events`` (the
snapshots as server-sent events). Every response forbids other origins' scripts and framing. On a
loopback address, requests naming another host (DNS rebinding) are refused. A client that stops reading
times out on its own socket after :data:`WRITE_TIMEOUT_S`; the live loop never waits for it (:mod:`.hub`).
"""

from __future__ import annotations

import ipaddress
import logging
import socket
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from typing import Dict, Optional, Tuple
from urllib.parse import urlsplit

from descent_pyg.live.web.hub import Hub

log = logging.getLogger(__name__)

STATIC_PACKAGE = "descent_pyg.live.web"
CONTENT_TYPES = {".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8",
                 ".css": "text/css; charset=utf-8", ".svg": "image/svg+xml"}
SECURITY_HEADERS = {
    "Content-Security-Policy": "default-src 'none'; script-src 'self'; style-src 'self'; connect-src 'self'; "
                               "img-src 'self'; base-uri 'none'; form-action 'none'; frame-ancestors 'none'",
    "X-Content-Type-Options": "nosniff", "Referrer-Policy": "no-referrer", "Cache-Control": "no-store",
}
KEEPALIVE_S = 5.0
WRITE_TIMEOUT_S = 10.0
LOOPBACK_NAMES = ("localhost", "127.0.0.1", "[::1]")


def static_files() -> Dict[str, Tuple[bytes, str]]:
    """``{name: (bytes, content type)}`` of the page files shipped in the package."""
    folder = resources.files(STATIC_PACKAGE) / "static"
    out = {}
    for entry in folder.iterdir():
        suffix = "." + entry.name.rsplit(".", 1)[-1]
        if entry.is_file() and suffix in CONTENT_TYPES:
            out[entry.name] = (entry.read_bytes(), CONTENT_TYPES[suffix])
    return out


def is_loopback(host: str) -> bool:
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return host == "localhost"


class DisplayServer(ThreadingHTTPServer):
    """Serves the page, the airfield and the snapshot stream.

    Args:
        address: ``(host, port)`` to bind (port 0: any free port).
        hub: the snapshot hub.
        airfield_json: the encoded airfield (:func:`~descent_pyg.live.web.geometry.airfield_geometry`).
    """

    daemon_threads = True
    allow_reuse_address = True

    def __init__(self, address: Tuple[str, int], hub: Hub, airfield_json: bytes) -> None:
        self.address_family = socket.AF_INET6 if ":" in address[0] else socket.AF_INET
        super().__init__(address, DisplayHandler)
        self.hub, self.airfield_json = hub, airfield_json
        self.files = static_files()
        self.stopping = threading.Event()
        port = self.server_address[1]
        self.allowed_hosts: Optional[set] = ({f"{n}:{port}" for n in LOOPBACK_NAMES} if is_loopback(address[0]) else None)

    @property
    def port(self) -> int:
        return int(self.server_address[1])


class DisplayHandler(BaseHTTPRequestHandler):
    """One connection of :class:`DisplayServer`."""

    server: DisplayServer
    timeout = WRITE_TIMEOUT_S
    protocol_version = "HTTP/1.1"

    def log_message(self, fmt: str, *args: object) -> None:
        log.debug("display %s: " + fmt, self.address_string(), *args)

    def _head(self, status: int, ctype: str, length: Optional[int]) -> None:
        self.send_response(status)
        self.send_header("Content-Type", ctype)
        if length is not None:
            self.send_header("Content-Length", str(length))
        for k, v in SECURITY_HEADERS.items():
            self.send_header(k, v)
        self.end_headers()

    def _send(self, status: int, body: bytes, ctype: str) -> None:
        self._head(status, ctype, len(body))
        if self.command != "HEAD":
            self.wfile.write(body)

    def _host_ok(self) -> bool:
        allowed = self.server.allowed_hosts
        return allowed is None or (self.headers.get("Host") or "").lower() in allowed

    def do_HEAD(self) -> None:  # noqa: N802 (http.server's naming)
        self.do_GET()

    def do_GET(self) -> None:  # noqa: N802
        if not self._host_ok():
            self._send(HTTPStatus.FORBIDDEN, b"host not allowed\n", "text/plain; charset=utf-8")
            return
        path = urlsplit(self.path).path
        files = self.server.files
        if path in ("/", "/index.html"):
            self._send(HTTPStatus.OK, *files["index.html"])
        elif path.startswith("/static/") and path[len("/static/"):] in files:
            self._send(HTTPStatus.OK, *files[path[len("/static/"):]])
        elif path == "/airfield.json":
            self._send(HTTPStatus.OK, self.server.airfield_json, "application/json")
        elif path == "/events" and self.command == "GET":
            self._stream()
        else:
            self._send(HTTPStatus.NOT_FOUND, b"not found\n", "text/plain; charset=utf-8")

    def _stream(self) -> None:
        """Server-sent events: the newest snapshot whenever one is published, a comment line meanwhile."""
        q = self.server.hub.connect()
        if q is None:
            self._send(HTTPStatus.SERVICE_UNAVAILABLE, b"too many clients\n", "text/plain; charset=utf-8")
            return
        self.close_connection = True
        try:
            self._head(HTTPStatus.OK, "text/event-stream", None)
            self.wfile.write(b"retry: 1000\n\n")
            while not (self.server.stopping.is_set() or q.closed):
                item = q.newest(KEEPALIVE_S)
                self.wfile.write(b"data: " + item + b"\n\n" if item is not None else b": keep-alive\n\n")
                self.wfile.flush()
        except OSError as exc:  # the client went away or stopped reading (socket timeout)
            log.debug("display client %s gone: %s", self.address_string(), exc)
        finally:
            self.server.hub.disconnect(q)

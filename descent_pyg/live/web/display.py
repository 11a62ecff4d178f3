"""The live display as one observer of the live loop: ``display(win, records, alert_events)`` once per tick.

:class:`WebDisplay` builds the tick's snapshot (:mod:`.ticks`), encodes it once and hands it to the
clients' bounded queues (:mod:`.hub`); the HTTP server (:mod:`.server`) runs in a daemon thread.
"""

from __future__ import annotations

import json
import logging
import threading
from typing import TYPE_CHECKING, Mapping, Optional, Sequence, Tuple

from descent_pyg.core.errors import DescentInputError
from descent_pyg.live.config import LiveConfig
from descent_pyg.live.tracks import Window
from descent_pyg.live.web.geometry import airfield_geometry
from descent_pyg.live.web.hub import Hub
from descent_pyg.live.web.server import DisplayServer
from descent_pyg.live.web.ticks import TickSnapshots

if TYPE_CHECKING:
    from descent_pyg.maps.airfield import Airfield

log = logging.getLogger(__name__)

DEFAULT_HOST = "127.0.0.1"


def parse_address(text: str) -> Tuple[str, int]:
    """``HOST:PORT``, ``[IPv6]:PORT``, ``:PORT`` or ``PORT`` -> ``(host, port)`` (host :data:`DEFAULT_HOST`
    unless given).

    Raises:
        DescentInputError: not an address with a port in 0..65535 (naming ``--serve``).
    """
    host, sep, port = str(text).strip().rpartition(":")
    host = host.strip("[]") if sep else ""
    try:
        num = int(port)
    except ValueError:
        num = -1
    if not 0 <= num <= 65535:
        raise DescentInputError(f"--serve takes HOST:PORT or PORT, got {text!r}", field="--serve")
    return host or DEFAULT_HOST, num


def _encode(obj: object) -> bytes:
    return json.dumps(obj, separators=(",", ":"), allow_nan=False).encode("utf-8")


class WebDisplay:
    """Serves the live display and publishes one snapshot per tick.

    Args:
        address: ``HOST:PORT`` (see :func:`parse_address`).
        airfield: the drawable airfield (:func:`~descent_pyg.live.web.geometry.airfield_geometry`).
    """

    def __init__(self, address: str, airfield: Mapping) -> None:
        self.snapshots = TickSnapshots()
        self.hub = Hub()
        try:
            self.server = DisplayServer(parse_address(address), self.hub, _encode(airfield))
        except OSError as exc:
            raise DescentInputError(f"cannot serve on {address!r} ({exc.strerror or exc})", field="--serve") from None
        self._thread: Optional[threading.Thread] = None

    @property
    def url(self) -> str:
        host, port = self.server.server_address[:2]
        return f"http://{'[' + host + ']' if ':' in host else host}:{port}/"

    def start(self) -> "WebDisplay":
        self._thread = threading.Thread(target=self.server.serve_forever, kwargs={"poll_interval": 0.2},
                                        name="live-display", daemon=True)
        self._thread.start()
        log.info("live display: %s", self.url)
        return self

    def __call__(self, win: Window, records: Sequence[Mapping], alert_events: Sequence[Mapping] = ()) -> None:
        """Publish the tick (never waits for a client)."""
        self.hub.publish(_encode(self.snapshots.snapshot(win, records, alert_events)))

    def close(self) -> None:
        self.server.stopping.set()
        self.hub.close()
        if self._thread is not None:
            self.server.shutdown()
            self._thread.join(timeout=5)
        self.server.server_close()


def open_display(address: str, airfield: Airfield, live: LiveConfig) -> WebDisplay:
    """A started display of ``airfield`` on ``address`` (runway strips as wide as the alerts' zones)."""
    return WebDisplay(address, airfield_geometry(airfield, live.runway_half_width_m)).start()

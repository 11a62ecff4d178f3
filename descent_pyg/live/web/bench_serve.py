"""The display's share of a live tick, for ``descent bench live --serve``: a started display with one client
reading its stream, publishing each benchmark tick as a live session with ``--serve`` does."""

from __future__ import annotations

import http.client
import logging
import threading
from typing import TYPE_CHECKING, List, Mapping

from descent_pyg.live.config import LiveConfig
from descent_pyg.live.output import prediction_records
from descent_pyg.live.predict import TickPrediction
from descent_pyg.live.tracks import Window
from descent_pyg.live.web.display import open_display

if TYPE_CHECKING:
    from descent_pyg.maps.airfield import Airfield

log = logging.getLogger(__name__)


class ServedTicks:
    """Publishes ticks to a display on an ephemeral localhost port, read by one client thread.

    Args:
        airfield: the benchmark's airfield.
        live: live settings (runway strip width).
        icao: airport code of the prediction records.
    """

    def __init__(self, airfield: "Airfield", live: LiveConfig, icao: str) -> None:
        self.display = open_display("127.0.0.1:0", airfield, live)
        self.frame, self.icao = airfield.airport.frame, icao
        self.alert_events: List[Mapping] = []  # filled by the benchmark's alert tracker, emptied per tick
        self.received = 0
        self._reader = threading.Thread(target=self._read, name="bench-display-client", daemon=True)
        self._reader.start()

    def _read(self) -> None:
        conn = http.client.HTTPConnection("127.0.0.1", self.display.server.port, timeout=30)
        try:
            conn.request("GET", "/events")
            resp = conn.getresponse()
            while line := resp.fp.readline():
                self.received += line.startswith(b"data: ")
        except OSError as exc:
            log.debug("bench display client stopped: %s", exc)
        finally:
            conn.close()

    def __call__(self, win: Window, pred: TickPrediction) -> None:
        """What ``--serve`` adds to a tick: the prediction records and the published snapshot."""
        self.display(win, list(prediction_records(pred, self.frame, self.icao)), self.alert_events)
        self.alert_events.clear()

    def close(self) -> None:
        self.display.close()

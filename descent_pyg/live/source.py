"""Line sources: a file, a growing file (``--follow``, like ``tail -f``) or standard input.

:meth:`LineSource.read` returns the complete lines available now (waiting up to ``timeout`` for more),
or ``None`` at the end of the input. A line still without its newline stays buffered; at the end of a
plain file it is returned as the last line, and a growing file's unfinished last line is reported by
:meth:`LineSource.close` (the caller counts it as ``truncated``). Memory is bounded: at most
``max_bytes`` are read per call.
"""

from __future__ import annotations

import os
import select
import sys
import time
from pathlib import Path
from typing import List, Optional

from descent_pyg.core.errors import DescentInputError

CHUNK = 1 << 16
MAX_BYTES_PER_READ = 1 << 22
POLL_S = 0.2


class LineSource:
    """Lines of ``path`` (``"-"`` for stdin).

    Args:
        path: the feed file, or ``"-"``.
        follow: keep reading a file as it grows (the end of the file is then never the end of the input).
    """

    def __init__(self, path: str, follow: bool = False, max_bytes: int = MAX_BYTES_PER_READ) -> None:
        self.name = "<stdin>" if path == "-" else str(path)
        self.follow = follow and path != "-"
        self.max_bytes = max_bytes
        if path == "-":
            self.fd, self._own = sys.stdin.fileno(), False
        else:
            try:
                self.fd, self._own = os.open(Path(path), os.O_RDONLY), True
            except OSError as exc:
                raise DescentInputError(f"cannot open the feed ({exc.strerror})", file=path) from None
        self._buf = b""
        self._eof = False
        self.unterminated = False  # the last line returned at the end of a plain file had no newline

    def _lines(self, final: bool) -> List[str]:
        parts = self._buf.split(b"\n")
        self._buf = parts.pop()
        if final and self._buf:
            parts.append(self._buf)
            self._buf = b""
            self.unterminated = True
        return [p.decode("utf-8", errors="replace").rstrip("\r") for p in parts]

    def read(self, timeout: float = POLL_S) -> Optional[List[str]]:
        """Complete lines available now; ``[]`` when none arrived within ``timeout``; ``None`` at the end."""
        if self._eof:
            return None
        got, deadline = 0, time.monotonic() + timeout
        while got < self.max_bytes:
            wait = max(0.0, deadline - time.monotonic()) if got == 0 else 0.0
            ready, _, _ = select.select([self.fd], [], [], wait)
            if not ready:
                break
            data = os.read(self.fd, CHUNK)
            if not data:
                if self.follow:
                    if got == 0 and time.monotonic() < deadline:
                        time.sleep(min(POLL_S, max(0.0, deadline - time.monotonic())))
                        continue
                    break
                self._eof = True
                lines = self._lines(final=True)
                return lines if lines else None
            self._buf += data
            got += len(data)
        return self._lines(final=False)

    def close(self) -> Optional[str]:
        """Close the input; returns an unfinished last line of a growing file (``None`` if there is none)."""
        tail = self._buf.decode("utf-8", errors="replace") if self._buf else None
        self._buf = b""
        if self._own:
            os.close(self.fd)
            self._own = False
        return tail

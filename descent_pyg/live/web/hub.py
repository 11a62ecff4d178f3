"""Snapshots to clients through bounded per-client queues: publishing never waits for a client.

Each client has a queue of at most ``maxlen`` encoded snapshots; a full queue drops its oldest, and
the client's sender takes only the newest (what it skips is counted), so a slow or stalled client falls
back to the newest tick and costs the live loop one append per tick.
"""

from __future__ import annotations

import threading
from collections import deque
from typing import Deque, Optional, Set

QUEUE_LEN = 2
MAX_CLIENTS = 16


class ClientQueue:
    """The snapshots waiting for one client (newest last)."""

    def __init__(self, maxlen: int = QUEUE_LEN) -> None:
        self._items: Deque[bytes] = deque(maxlen=maxlen)
        self._cond = threading.Condition()
        self.closed = False
        self.dropped = 0

    def put(self, item: bytes) -> None:
        """Append without waiting (a full queue forgets its oldest)."""
        with self._cond:
            if len(self._items) == self._items.maxlen:
                self.dropped += 1
            self._items.append(item)
            self._cond.notify()

    def newest(self, timeout: float) -> Optional[bytes]:
        """The newest snapshot (older ones are dropped), waiting up to ``timeout``; ``None`` if none came."""
        with self._cond:
            self._cond.wait_for(lambda: self._items or self.closed, timeout)
            if not self._items:
                return None
            item = self._items.pop()
            self.dropped += len(self._items)
            self._items.clear()
            return item

    def close(self) -> None:
        with self._cond:
            self.closed = True
            self._cond.notify_all()

    def __len__(self) -> int:
        with self._cond:
            return len(self._items)


class Hub:
    """The connected clients and the newest snapshot (sent first to a client that connects)."""

    def __init__(self, maxlen: int = QUEUE_LEN, max_clients: int = MAX_CLIENTS) -> None:
        self.maxlen, self.max_clients = maxlen, max_clients
        self._clients: Set[ClientQueue] = set()
        self._lock = threading.Lock()
        self.latest: Optional[bytes] = None
        self.published = 0

    def connect(self) -> Optional[ClientQueue]:
        """A new client's queue, or ``None`` when :attr:`max_clients` are connected."""
        with self._lock:
            if len(self._clients) >= self.max_clients:
                return None
            q = ClientQueue(self.maxlen)
            if self.latest is not None:
                q.put(self.latest)
            self._clients.add(q)
            return q

    def disconnect(self, q: ClientQueue) -> None:
        with self._lock:
            self._clients.discard(q)
        q.close()

    def publish(self, item: bytes) -> None:
        """Hand ``item`` to every client (never waits for one)."""
        with self._lock:
            self.latest = item
            self.published += 1
            clients = list(self._clients)
        for q in clients:
            q.put(item)

    @property
    def num_clients(self) -> int:
        with self._lock:
            return len(self._clients)

    def close(self) -> None:
        with self._lock:
            clients, self._clients = list(self._clients), set()
        for q in clients:
            q.close()

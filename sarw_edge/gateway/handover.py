"""The hub's events on their way from the server's thread to the gateway
node's (:class:`EventQueue`).

Publications (pass-through, head poses, meshes) wait in a bounded queue, the
oldest dropped and counted, so a burst the node thread cannot carry to zenoh
never grows memory or latency; the rest (hologram moves and releases, whose
topics' rules are ``urgent``; subscriptions, services, disconnects) are never
dropped. One hand-over serves everything queued meanwhile.
"""

from __future__ import annotations

import threading
from collections import deque

from sarw_edge.gateway.events import ClientClosed, ClientPublished, Event


class EventQueue:
    def __init__(self, limit: int, max_bytes: int) -> None:
        self.limit = limit
        self.max_bytes = max_bytes
        self._lock = threading.Lock()
        self._pubs: deque[ClientPublished] = deque()
        self._other: list[Event] = []
        self._posted = False
        #: bytes of publications waiting
        self.bytes = 0
        #: publications dropped, the oldest first
        self.dropped = 0

    def put(self, events: list[Event]) -> bool:
        """Queue ``events`` (any thread); whether a hand-over must be made (none is pending)."""
        with self._lock:
            for ev in events:
                if isinstance(ev, ClientPublished) and not ev.urgent:
                    self._pubs.append(ev)
                    self.bytes += len(ev.msg_json)
                    while len(self._pubs) > self.limit or self.bytes > self.max_bytes:
                        self.bytes -= len(self._pubs.popleft().msg_json)
                        self.dropped += 1
                else:
                    self._other.append(ev)
            if self._posted:
                return False
            self._posted = True
            return True

    def take(self) -> list[list[Event]]:
        """What waits, in the order to handle it: a client's disconnect last,
        after everything it sent before it."""
        with self._lock:
            other, self._other = self._other, []
            pubs: list[Event] = list(self._pubs)
            self._pubs.clear()
            self.bytes = 0
            self._posted = False
        return [
            [e for e in other if not isinstance(e, ClientClosed)],
            pubs,
            [e for e in other if isinstance(e, ClientClosed)],
        ]

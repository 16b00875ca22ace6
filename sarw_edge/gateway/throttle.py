"""Failed authentication, throttled per source address; tokens kept out of logs.

:class:`AuthThrottle` (sans I/O, time given): an address that fails
``max_failures`` times within ``window_s`` is refused without a check for
``block_s`` seconds, doubled at each block that follows soon after the last,
up to ``max_block_s``: guessing tokens goes from the 1,500 a second a server
answers to a handful a minute. It says what to log: the first failure of an
address, then one line per address per window with the counts, never one
line per attempt (a flood of attempts is not a flood of log lines).

:class:`RedactTokens` is a logging filter that rewrites ``token=...`` and
``Bearer ...`` in any record (the WebSocket library logs request lines at
debug level), so a token never appears in a log line.
"""

from __future__ import annotations

import logging
import re
from collections import OrderedDict
from dataclasses import dataclass


@dataclass
class _Source:
    failures: list[float]
    blocked_until: float = 0.0
    block_s: float = 0.0
    logged_at: float = -1e18
    unlogged: int = 0
    refused_blocked: int = 0


class AuthThrottle:
    def __init__(
        self,
        max_failures: int = 5,
        window_s: float = 10.0,
        block_s: float = 5.0,
        max_block_s: float = 300.0,
        max_sources: int = 10_000,
    ) -> None:
        self.max_failures = max_failures
        self.window_s = window_s
        self.block_s = block_s
        self.max_block_s = max_block_s
        self.max_sources = max_sources
        self._sources: OrderedDict[str, _Source] = OrderedDict()
        self.failures = 0
        self.throttled = 0

    def _get(self, addr: str) -> _Source:
        s = self._sources.get(addr)
        if s is None:
            s = self._sources[addr] = _Source([])
            if len(self._sources) > self.max_sources:  # bounded: the oldest address is forgotten
                self._sources.popitem(last=False)
        else:
            self._sources.move_to_end(addr)
        return s

    def blocked(self, addr: str, now: float) -> bool:
        """Whether ``addr`` is refused unchecked now (counted, not logged)."""
        s = self._sources.get(addr)
        if s is None or now >= s.blocked_until:
            return False
        self.throttled += 1
        s.refused_blocked += 1
        return True

    def failed(self, addr: str, now: float) -> str | None:
        """A failed attempt from ``addr``; the line to log, if any."""
        self.failures += 1
        s = self._get(addr)
        s.failures = [t for t in s.failures if now - t < self.window_s] + [now]
        s.unlogged += 1
        blocked = ""
        if len(s.failures) >= self.max_failures:
            recent = now - s.blocked_until < self.window_s + s.block_s
            s.block_s = min(self.max_block_s, s.block_s * 2 if recent and s.block_s else self.block_s)
            s.blocked_until = now + s.block_s
            s.failures = []
            blocked = f"; refusing it unchecked for {s.block_s:g} s"
        if now - s.logged_at < self.window_s and not blocked:
            return None
        n, skipped, s.unlogged, s.refused_blocked = s.unlogged, s.refused_blocked, 0, 0
        s.logged_at = now
        extra = f" ({skipped} more refused while blocked)" if skipped else ""
        return f"{n} failed authentication(s) from {addr}{extra}{blocked}"

    def succeeded(self, addr: str) -> None:
        self._sources.pop(addr, None)


_TOKEN = re.compile(r"(token=)[^&\s'\"]+", re.IGNORECASE)
_BEARER = re.compile(r"(bearer\s+)[^\s'\"]+", re.IGNORECASE)


def redact(text: str) -> str:
    return _BEARER.sub(r"\1<redacted>", _TOKEN.sub(r"\1<redacted>", text))


class RedactTokens(logging.Filter):
    """Rewrite tokens out of a record's message (its arguments merged in)."""

    def filter(self, record: logging.LogRecord) -> bool:
        msg = record.getMessage()
        clean = redact(msg)
        if clean != msg:
            record.msg, record.args = clean, None
        return True


def install_redaction(
    names: tuple[str, ...] = ("websockets", "websockets.server", "sarw_edge.gateway", "sarw_edge.gateway.websockets"),
) -> None:
    """Put :class:`RedactTokens` on the loggers that may see a request line
    (filters on a logger do not reach its children, so each is named)."""
    for name in names:
        lg = logging.getLogger(name)
        if not any(isinstance(f, RedactTokens) for f in lg.filters):
            lg.addFilter(RedactTokens())

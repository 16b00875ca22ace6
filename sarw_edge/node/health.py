"""Counting rejected input and survived failures per cause, logging each cause
once per interval."""

from __future__ import annotations

import logging
import traceback

from sarw_edge.errors import SarwError


class _PerCause:
    """Counts per cause; whether to log this one now (the first of a cause, then
    once per ``interval``) and how many of it were not logged since."""

    def __init__(self, log: logging.Logger, interval: float) -> None:
        self.log = log
        self.interval = interval
        self.counts: dict[str, int] = {}
        self._last_log: dict[str, float] = {}
        self._suppressed: dict[str, int] = {}

    def _count(self, cause: str, now: float) -> tuple[bool, bool, int]:
        """(log it now, first of its cause, suppressed since the last log line)."""
        self.counts[cause] = self.counts.get(cause, 0) + 1
        last = self._last_log.get(cause)
        if last is None or now - last >= self.interval:
            self._last_log[cause] = now
            return True, last is None, self._suppressed.pop(cause, 0)
        self._suppressed[cause] = self._suppressed.get(cause, 0) + 1
        return False, False, 0

    @property
    def total(self) -> int:
        return sum(self.counts.values())


class Rejections(_PerCause):
    """Per-cause counters of dropped input, with rate-limited logging.

    ``record`` is called with the clock's time so that the core stays free of
    clock reads; the first rejection of a cause in each ``interval`` is logged
    (with how many were suppressed since the last log line).
    """

    def __init__(self, log: logging.Logger, interval: float = 10.0) -> None:
        super().__init__(log, interval)

    def record(self, where: str, err: SarwError, now: float) -> None:
        cause = err.cause
        log_now, _first, extra = self._count(cause, now)
        if log_now:
            more = f" ({extra} more since last report)" if extra else ""
            self.log.warning("rejected input on %s [%s]: %s%s", where, cause, err, more)


class Failures(_PerCause):
    """Per-cause counters of a node's own failures (bugs it survived), cause
    ``<where>:<exception type>``. The first of a cause is logged with its
    traceback; later ones once per ``interval``, with how many were not."""

    def __init__(self, log: logging.Logger, interval: float = 10.0) -> None:
        super().__init__(log, interval)
        #: the latest failure, ``<cause>: <message>`` (for status and the supervisor)
        self.last = ""

    def record(self, where: str, err: BaseException, now: float) -> None:
        cause = f"{where}:{type(err).__name__}"
        self.last = f"{cause}: {str(err)[:200]}"
        log_now, first, extra = self._count(cause, now)
        if first:
            tb = "".join(traceback.format_exception(type(err), err, err.__traceback__))
            self.log.error("failure in %s (a bug; the node goes on): %s\n%s", where, err, tb.rstrip())
        elif log_now:
            self.log.error("failure in %s again (%d more since last report): %s", where, extra, err)

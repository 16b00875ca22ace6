"""What a supervisor remembers of each node across its restarts (sans I/O).

A node's counters live in its process and die with it; its supervisor keeps
them: the last ``NodeHealth`` of each incarnation (rejections and errors per
cause, the last error), the process's pid (from its presence), how it ended
(exit code or signal, and the last ``error:`` line it printed), and totals
over every incarnation. :meth:`NodeHistory.report` is the node's
:class:`~sarw_edge.protocol.frames.NodeReport`, which the supervisor serves
on ``device/<device_id>/report`` and ``sarw-edge status`` prints.
"""

from __future__ import annotations

from collections import deque
from dataclasses import replace

from sarw_edge.protocol.frames import IncarnationReport, NodeHealth, NodePresence, NodeReport

#: incarnations listed per node (older ones still count in the totals)
KEEP = 16


def _add(total: dict[str, int], part: dict[str, int]) -> None:
    for k, v in part.items():
        total[k] = total.get(k, 0) + v


class NodeHistory:
    """One supervised node: its incarnations, newest last."""

    def __init__(self, node_id: str, kind: str) -> None:
        self.node_id = node_id
        self.kind = kind
        self.runs: deque[IncarnationReport] = deque()
        #: counts of incarnations no longer listed
        self._dropped_rejected: dict[str, int] = {}
        self._dropped_errors: dict[str, int] = {}
        #: the process running now (pid), until its incarnation is known
        self._pid = 0
        self._pid_started = 0.0
        self.last_error = ""

    def _index(self, incarnation: str) -> int:
        """Where ``incarnation`` is in :attr:`runs` (added when new)."""
        for i, r in enumerate(self.runs):
            if r.incarnation == incarnation:
                return i
        self.runs.append(IncarnationReport(incarnation, self._pid, self._pid_started))
        while len(self.runs) > KEEP:
            old = self.runs.popleft()
            _add(self._dropped_rejected, old.rejected)
            _add(self._dropped_errors, old.errors)
        return len(self.runs) - 1

    def _update(self, incarnation: str, **changes: object) -> None:
        i = self._index(incarnation)
        self.runs[i] = replace(self.runs[i], **changes)  # type: ignore[arg-type]

    def started(self, pid: int, wall: float) -> None:
        """A process of this node was started."""
        self._pid, self._pid_started = pid, wall

    def on_presence(self, p: NodePresence) -> None:
        if p.pid:
            self._update(p.incarnation, pid=p.pid)
        else:
            self._index(p.incarnation)

    def on_health(self, h: NodeHealth) -> None:
        last = self.runs[self._index(h.incarnation)].last_error
        self._update(
            h.incarnation,
            uptime_s=h.uptime_s,
            rejected=dict(h.rejected),
            errors=dict(h.errors),
            last_error=h.last_error or last,
        )

    def exited(self, pid: int, how: str, last_line: str) -> None:
        """The process ``pid`` ended (``how``: its exit code or signal);
        ``last_line``: the last error line it printed, if any."""
        i = next((i for i in range(len(self.runs) - 1, -1, -1) if self.runs[i].pid == pid), None)
        if i is None:  # it died before it reported anything
            i = self._index(f"pid-{pid}")
            self.runs[i] = replace(self.runs[i], pid=pid)
        run = self.runs[i] = replace(self.runs[i], exit=how, last_error=last_line or self.runs[i].last_error)
        self.last_error = run.last_error or how

    def report(self, state: str, restarts: int, quick_exits: int, restart_in_s: float) -> NodeReport:
        rejected = dict(self._dropped_rejected)
        errors = dict(self._dropped_errors)
        for r in self.runs:
            _add(rejected, r.rejected)
            _add(errors, r.errors)
        return NodeReport(
            self.node_id,
            self.kind,
            state,
            restarts,
            quick_exits,
            max(0.0, restart_in_s),
            self.last_error,
            rejected,
            errors,
            list(self.runs),
        )

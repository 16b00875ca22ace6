"""Which VPT worker serves which human: rendezvous (highest-random-weight)
hashing over the live workers.

Every worker sees the same set of live workers (liveliness tokens joined with
their presence frames) and computes the same owner for each human, with no
coordination: the owner of ``human`` is the worker ``w`` with the largest
``blake2b(w + "\\0" + human)``. When a worker goes, only its humans move
(each to the next-highest worker); a joining worker takes about ``1/n`` of
the humans, from every other worker alike.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable
from dataclasses import dataclass

from sarw_edge.errors import KeyExprError
from sarw_edge.protocol import keys


def weight(worker: str, item: str) -> int:
    """The rendezvous weight of ``item`` on ``worker`` (64 bits)."""
    h = hashlib.blake2b(f"{worker}\0{item}".encode(), digest_size=8)
    return int.from_bytes(h.digest(), "big")


def owner(item: str, workers: Iterable[str]) -> str | None:
    """The worker that serves ``item`` (``None`` when there is none)."""
    best: tuple[int, str] | None = None
    for w in workers:
        k = (weight(w, item), w)
        if best is None or k > best:
            best = k
    return None if best is None else best[1]


@dataclass(frozen=True)
class Incarnation:
    """One node process, as its liveliness token names it."""

    device_id: str
    node_id: str
    incarnation: str

    @property
    def worker(self) -> str:
        """The name hashed for assignment: ``device/node`` (a restarted worker
        gets its humans back)."""
        return f"{self.device_id}/{self.node_id}"


def parse_token(token_key: str) -> Incarnation | None:
    """The node behind a ``live`` token key, or ``None`` for another key."""
    try:
        p = keys.parse(token_key)
    except KeyExprError:
        return None
    if p.stream != "live":
        return None
    return Incarnation(p.ids["device_id"], p.ids["node_id"], p.ids["incarnation"])


class WorkerSet:
    """The live workers of one kind, from tokens (``on_token``) and presence
    frames (``on_presence``): a token counts once its presence said the kind.
    ``self_`` (this worker) always counts."""

    def __init__(self, self_: Incarnation, kind: str) -> None:
        self.self_ = self_
        self.kind = kind
        self._alive: set[Incarnation] = set()
        self._kinds: dict[Incarnation, str] = {}

    def on_token(self, token_key: str, alive: bool) -> bool:
        """A token appeared or went; returns whether the member set changed."""
        inc = parse_token(token_key)
        if inc is None or inc == self.self_:
            return False
        before = self.members()
        if alive:
            self._alive.add(inc)
        else:
            self._alive.discard(inc)
            self._kinds.pop(inc, None)
        return self.members() != before

    def on_presence(self, device_id: str, node_id: str, incarnation: str, kind: str) -> bool:
        inc = Incarnation(device_id, node_id, incarnation)
        if inc == self.self_:
            return False
        before = self.members()
        self._kinds[inc] = kind
        return self.members() != before

    def members(self) -> tuple[str, ...]:
        """Sorted worker names, this one included."""
        live = {i.worker for i in self._alive if self._kinds.get(i) == self.kind}
        live.add(self.self_.worker)
        return tuple(sorted(live))

    def owner(self, item: str) -> str:
        o = owner(item, self.members())
        assert o is not None  # members() always holds self
        return o

    def mine(self, item: str) -> bool:
        return self.owner(item) == self.self_.worker

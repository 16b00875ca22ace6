"""A :class:`ClaimClient` wired to a node: requests sent with ``node.request``,
ownership events subscribed, retries sent from the node's tick.

::

    class Robot(Node[...]):
        def start(self) -> None:
            self.claims = ClaimLink(self, AgentKind.ROBOT, on_change=self.on_claim)
        def tick(self, now: float) -> None:
            self.claims.tick(now)
        def on_claim(self, view: ClaimView) -> None:
            if view.status is ClaimStatus.GRANTED: ...

Any object with the node's ``workspace``, ``node_id``, ``source``,
``token_key``, ``clock``, ``request``, ``subscribe`` and ``publish`` works
(the gateway passes its per-connection agent id and token); one with
``watch`` also follows the coordinator's ``coord/epoch/<n>`` token, so that
during an outage releases wait and moves are held (newest only), and all go
out the moment it is back (:class:`ClaimClient`, Outages).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any, Protocol

from sarw_edge.coordinator.mirror import TableMirror
from sarw_edge.manipulation.client import ClaimClient, ClaimStatus, ClaimView, Outgoing
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import AgentKind, Frame, HologramState, HologramStates, Pose


class _Clock(Protocol):
    def now(self) -> float: ...


class NodeLike(Protocol):
    @property
    def workspace(self) -> str: ...
    @property
    def node_id(self) -> str: ...
    @property
    def source(self) -> str: ...
    @property
    def token_key(self) -> str: ...

    clock: Any

    def request(
        self,
        keyexpr: str,
        payload: Frame | None,
        on_reply: Callable[[list[tuple[str, Frame]]], None],
        timeout: float = 2.0,
    ) -> None: ...

    def subscribe(self, keyexpr: str, expected: Any, handler: Callable[[str, Any], None]) -> Any: ...

    def publish(self, key: str, frame: Frame) -> None: ...


class ClaimLink:
    """Claims of one agent over a node's bus. ``on_change(view)`` is called on
    the node's thread whenever a hologram's status changes."""

    def __init__(
        self,
        node: NodeLike,
        agent_kind: AgentKind,
        priority: int = 0,
        on_change: Callable[[ClaimView], None] | None = None,
        agent_id: str | None = None,
        token: str | None = None,
        retry_s: float = 0.03,
        timeout_s: float = 3.0,
        request_timeout_s: float = 2.0,
        release_timeout_s: float = 60.0,
    ) -> None:
        self.node = node
        self.client = ClaimClient(
            node.workspace,
            agent_id or node.node_id,
            agent_kind,
            token or node.token_key,
            node.source,
            priority,
            retry_s,
            timeout_s,
            release_timeout_s=release_timeout_s,
        )
        self.on_change = on_change
        self.request_timeout_s = request_timeout_s
        self._epochs: set[str] = set()
        node.subscribe(keys.pattern(node.workspace, "coord.ownership"), None, self._on_event)
        # a lease that ended while its events could not reach us (our host cut
        # off) shows in the states, taken from the live coordinator only
        self.table = TableMirror()
        node.subscribe(keys.pattern(node.workspace, "holograms.state"), HologramStates, self._on_states)
        watch = getattr(node, "watch", None)
        if watch is not None:
            watch(keys.pattern(node.workspace, "coord.epoch"), self._on_coordinator)

    def _now(self) -> float:
        return float(self.node.clock.now())

    def _notify(self, before: ClaimStatus, view: ClaimView | None) -> None:
        if view is not None and view.status is not before and self.on_change is not None:
            self.on_change(view)

    def _send(self, out: Outgoing) -> None:
        def on_reply(replies: list[tuple[str, Frame]]) -> None:
            before = self.client.status(out.hologram_id)
            self._notify(before, self.client.on_reply(out, replies, self._now()))

        self.node.request(out.key, out.frame, on_reply, self.request_timeout_s)

    def claim(self, hologram_id: str) -> None:
        self._send(self.client.claim(hologram_id, self._now()))

    def accept(self, hologram_id: str) -> None:
        """Take the hologram offered to us (answered like a claim)."""
        self._send(self.client.accept(hologram_id, self._now()))

    def offer(self, hologram_id: str, to_agent: str) -> None:
        """Offer our hologram to ``to_agent``; ``withdraw`` takes it back."""
        self._send(self.client.offer(hologram_id, to_agent, self._now()))

    def withdraw(self, hologram_id: str) -> None:
        self._send(self.client.withdraw(hologram_id, self._now()))

    def offers(self) -> dict[str, str]:
        """Holograms offered to this agent: hologram id -> the holder."""
        return self.client.offers()

    def release(self, hologram_id: str, pose: Pose | None = None, reason: str = "") -> None:
        self._send(self.client.release(hologram_id, self._now(), pose, reason))

    def move(self, hologram_id: str, pose: Pose) -> None:
        """Publish the move of a held hologram (held, newest only, while the
        coordinator is gone, and sent again when it is back)."""
        frame = self.client.move(hologram_id, pose, self._now())
        key = keys.key(self.node.workspace, "hologram.move", hologram_id=hologram_id, agent_id=self.client.agent_id)
        self.node.publish(key, frame)

    def tick(self, now: float) -> None:
        """Send the retries that are due (call from the node's tick)."""
        before = self._statuses()  # before ``due``: a claim it times out is a change to tell
        self._sent(self.client.due(now), before)

    def _statuses(self) -> dict[str, ClaimStatus]:
        return {h: self.client.status(h) for h in self.client.known()}

    def _sent(self, outs: list[Outgoing], before: dict[str, ClaimStatus]) -> None:
        """Send ``outs``; tell ``on_change`` of every status that is not what
        it was in ``before`` (taken before the client decided them)."""
        for out in outs:
            self._send(out)
        for h, st in before.items():
            self._notify(st, self.client.view(h))

    def _on_states(self, key: str, frame: HologramStates) -> None:
        for st in self.table.apply(frame):
            if self.client.knows(st.hologram_id):
                before = self.client.status(st.hologram_id)
                self._notify(before, self.client.on_state(st, self.table.epoch, self._now()))

    def _on_coordinator(self, token: str, alive: bool) -> None:
        if alive:
            self._epochs.add(token)
            self.table.coordinator_up(keys.epoch_of(token))
        else:
            self._epochs.discard(token)
            self.table.coordinator_down(keys.epoch_of(token))
        up = bool(self._epochs)
        if up == self.client.coordinator_up and not (alive and up):
            return
        before = self._statuses()
        self._sent(self.client.on_coordinator(up, self._now()), before)
        if up:
            for key, frame in self.client.held_moves():
                self.node.publish(key, frame)

    def orphans(self, states: Iterable[HologramState]) -> list[str]:
        """See :meth:`ClaimClient.orphans`."""
        return self.client.orphans(states)

    def status(self, hologram_id: str) -> ClaimStatus:
        return self.client.status(hologram_id)

    def view(self, hologram_id: str) -> ClaimView:
        return self.client.view(hologram_id)

    def _on_event(self, key: str, frame: Frame) -> None:
        hid = getattr(frame, "hologram_id", "")
        before = self.client.status(hid)
        self._notify(before, self.client.on_ownership(key, frame, self._now()))

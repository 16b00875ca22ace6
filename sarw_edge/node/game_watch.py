"""Where the game stands, for a node that waits for its start (the robot agent,
the simulated human).

A :class:`GameWatch` listens to ``game/events`` and, because a node that
starts (or restarts) after the referee's one ``start`` event would wait for
it forever, also asks the referee's ``game/state`` queryable: at once, and
every ``ask_every_s`` until it knows the game started (the referee may not
be up yet; its ``start`` event then comes as usual).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from sarw_edge.node.base import Node
from sarw_edge.protocol.frames import Frame, GameEvent, GameState


class GameWatch:
    """``started`` / ``ended`` as the referee says; ``on_start()`` and
    ``on_end()`` are called once each, on the node's thread."""

    def __init__(
        self,
        node: Node[Any],
        on_start: Callable[[], None] | None = None,
        on_end: Callable[[], None] | None = None,
        ask_every_s: float = 2.0,
    ) -> None:
        self.node = node
        self.on_start = on_start
        self.on_end = on_end
        self.ask_every_s = ask_every_s
        self.started = False
        self.ended = False
        #: the referee's latest answer (None: none yet)
        self.state: GameState | None = None
        self._asked_at = -1e18
        node.subscribe(node.pattern("game.events"), GameEvent, self._on_event)
        self.ask(node.clock.now())

    def ask(self, now: float) -> None:
        self._asked_at = now
        self.node.request(self.node.key("game.state"), None, self._on_state)

    def tick(self, now: float) -> None:
        """Ask again while the start is not known (call from the node's tick)."""
        if not self.started and now - self._asked_at >= self.ask_every_s:
            self.ask(now)

    def _on_state(self, replies: list[tuple[str, Frame]]) -> None:
        for _key, f in replies:
            if isinstance(f, GameState):
                self.state = f
                if f.started:
                    if not self.started:
                        self.node.count("game_joined_running")
                    self._start()
                if f.ended:
                    self._end()

    def _on_event(self, key: str, ev: GameEvent) -> None:
        if ev.kind == "start":
            self._start()
        elif ev.kind == "end":
            self._end()

    def _start(self) -> None:
        if not self.started:
            self.started = True
            if self.on_start is not None:
                self.on_start()

    def _end(self) -> None:
        if not self.ended:
            self.ended = True
            if self.on_end is not None:
                self.on_end()

"""Clocks: nodes read time only from the clock they are given."""

from __future__ import annotations

import time
from typing import Protocol


class Clock(Protocol):
    def now(self) -> float:
        """Seconds (epoch seconds on a wall clock; simulated seconds under lockstep)."""
        ...


class WallClock:
    def now(self) -> float:
        return time.time()


class SimClock:
    """A clock the lockstep driver sets; it never moves by itself."""

    def __init__(self, start: float = 0.0) -> None:
        self._t = start

    def now(self) -> float:
        return self._t

    def set(self, t: float) -> None:
        if t < self._t:
            raise ValueError(f"simulated time may not go back ({t} < {self._t})")
        self._t = t

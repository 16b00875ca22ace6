"""ROS header stamps and sarw stamps (pure).

Both are wall-clock UTC: a ROS 2 ``builtin_interfaces/Time`` is seconds and
nanoseconds since the Unix epoch, a sarw ``Header.stamp`` the same as a float.
A robot whose clock is not synchronised, or that runs on ``use_sim_time``
(stamps from a simulator's ``/clock``), breaks that; :class:`StampMapper`
handles the three cases a user can choose (``stamps:`` of the bridge):

* ``ros``: the header stamp as it is; one further than ``max_skew_s`` from
  the bridge's own clock is refused (``stamp:skewed``), so a skewed robot is
  noticed instead of silently misplacing holograms;
* ``offset``: the header stamp plus an offset learned from the messages
  themselves: the smallest ``received - stamp`` seen over ``window_s``
  (transport delay only ever adds, so the minimum is the clock offset plus
  the fastest delivery); for a skewed clock or sim time that runs at real
  speed. Stamps the bridge sends to ROS get the offset taken back off;
* ``receipt``: the time the bridge received the message (stamps lose the
  sensor's latency; for sim time that runs at any speed).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

from sarw_edge.errors import BridgeError, ConfigError

MODES = ("ros", "offset", "receipt")


def seconds(sec: int, nanosec: int) -> float:
    """A ``builtin_interfaces/Time`` as float seconds."""
    return float(sec) + float(nanosec) * 1e-9


def sec_nanosec(stamp: float) -> tuple[int, int]:
    """Float seconds as ``(sec, nanosec)`` with ``0 <= nanosec < 1e9`` (negative clamps to 0)."""
    if not math.isfinite(stamp) or stamp <= 0:
        return (0, 0)
    sec = math.floor(stamp)
    ns = round((stamp - sec) * 1e9)
    if ns >= 1_000_000_000:
        sec, ns = sec + 1, ns - 1_000_000_000
    return (int(sec), int(ns))


@dataclass
class StampMapper:
    """ROS stamps to sarw stamps and back, by ``mode`` (see the module doc)."""

    mode: str = "ros"
    max_skew_s: float = 5.0
    window_s: float = 10.0
    #: (received, received - stamp) over the window, for the running minimum
    _deltas: deque[tuple[float, float]] = field(default_factory=deque)
    offset: float = 0.0

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ConfigError(f"stamps: expected one of {', '.join(MODES)}, got {self.mode!r}", field="stamps")

    def to_sarw(self, stamp: float, received: float) -> float:
        """The sarw stamp of a message stamped ``stamp`` (ROS time) that came at
        ``received`` (this machine's wall clock)."""
        if self.mode == "receipt":
            return received
        if not math.isfinite(stamp):
            raise BridgeError("header.stamp", "a finite time", stamp, cause="stamp:invalid")
        if self.mode == "ros":
            if abs(received - stamp) > self.max_skew_s:
                raise BridgeError(
                    "header.stamp",
                    f"within {self.max_skew_s:g} s of this clock (or stamps: offset / receipt)",
                    f"{stamp:.3f}, {received - stamp:+.3f} s off",
                    cause="stamp:skewed",
                )
            return stamp
        d = self._deltas
        delta = received - stamp
        while d and d[-1][1] >= delta:  # a monotonic deque keeps the window's minimum at the front
            d.pop()
        d.append((received, delta))
        while d[0][0] < received - self.window_s:
            d.popleft()
        self.offset = d[0][1]
        return stamp + self.offset

    def to_ros(self, stamp: float) -> float:
        """The ROS stamp of a sarw stamp (for messages the bridge publishes)."""
        return stamp - self.offset if self.mode == "offset" else stamp

"""Transports: the bus interface, an in-memory bus, and the Zenoh bus.

Only :mod:`sarw_edge.bus.zenoh_bus` imports zenoh; import it explicitly.
"""

from sarw_edge.bus.base import Bus, Handle, Inbox
from sarw_edge.bus.memory import MemoryBus, MemoryNetwork

__all__ = ["Bus", "Handle", "Inbox", "MemoryBus", "MemoryNetwork"]

"""Nodes and their two drivers (processes over Zenoh; lockstep in-process)."""

from sarw_edge.node.base import Node, NodeContext, new_incarnation
from sarw_edge.node.clock import Clock, SimClock, WallClock
from sarw_edge.node.lockstep import Lockstep
from sarw_edge.node.params import NoParams, parse_params

__all__ = [
    "Clock",
    "Lockstep",
    "NoParams",
    "Node",
    "NodeContext",
    "SimClock",
    "WallClock",
    "new_incarnation",
    "parse_params",
]

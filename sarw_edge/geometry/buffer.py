"""A transform buffer: a frame graph of static and timestamped transforms.

Each edge holds ``T_parent_child``: static edges (``set_static``, e.g. the
camera on the robot, ``T_base_link_camera`` from the device file) hold one
value for all time; dynamic edges (``add``, fed from the bus's ``tf`` stream
with :meth:`TransformBuffer.add_frame`) hold a history of stamped values.

``lookup(target, source, t)`` returns ``T_target_source`` at time ``t`` by
walking the graph (breadth-first, either direction of an edge) and, on each
dynamic edge, interpolating between the two samples around ``t`` (linear in
translation, slerp in rotation).

Out-of-range policy (explicit): a ``t`` before an edge's first sample or after
its last by at most ``tolerance`` seconds uses that end sample (no
extrapolation); further out raises :class:`TransformError`. Frames that are
unknown or not connected raise :class:`TransformError` too. History older than
``cache_time`` behind an edge's newest sample is dropped.
"""

from __future__ import annotations

import bisect
import itertools
from collections import deque
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sarw_edge.errors import TransformError
from sarw_edge.geometry.quaternions import check_quat, quat_slerp
from sarw_edge.geometry.transforms import (
    check_transform,
    invert_transform,
    matrix_from_pose,
    pose_from_matrix,
)
from sarw_edge.protocol.frames import Transforms

Array = NDArray[np.float64]


@dataclass
class _Edge:
    parent: str
    child: str
    static: bool
    stamps: list[float] = field(default_factory=list)
    positions: list[Array] = field(default_factory=list)
    quats: list[Array] = field(default_factory=list)

    def insert(self, stamp: float, position: Array, quat: Array, cache_time: float) -> None:
        if self.static:
            self.stamps, self.positions, self.quats = [stamp], [position], [quat]
            return
        i = bisect.bisect_right(self.stamps, stamp)
        if i > 0 and self.stamps[i - 1] == stamp:  # same stamp: newest value wins
            self.positions[i - 1], self.quats[i - 1] = position, quat
        else:
            self.stamps.insert(i, stamp)
            self.positions.insert(i, position)
            self.quats.insert(i, quat)
        cut = bisect.bisect_left(self.stamps, self.stamps[-1] - cache_time)
        if cut > 0:
            del self.stamps[:cut], self.positions[:cut], self.quats[:cut]

    def at(self, t: float | None, tolerance: float) -> Array:
        """``T_parent_child`` at ``t`` (``None``: the newest)."""
        if self.static or t is None or (len(self.stamps) == 1 and abs(t - self.stamps[0]) <= tolerance):
            j = -1 if not self.static else 0
            return matrix_from_pose(self.positions[j], self.quats[j])
        first, last = self.stamps[0], self.stamps[-1]
        if t < first - tolerance or t > last + tolerance:
            raise TransformError(
                f"transform {self.parent} -> {self.child}: time {t:.6f} outside the buffer "
                f"[{first:.6f}, {last:.6f}] by more than {tolerance} s",
                field="t",
                cause="transform:time",
            )
        if t <= first:
            return matrix_from_pose(self.positions[0], self.quats[0])
        if t >= last:
            return matrix_from_pose(self.positions[-1], self.quats[-1])
        i = bisect.bisect_right(self.stamps, t)
        t0, t1 = self.stamps[i - 1], self.stamps[i]
        s = (t - t0) / (t1 - t0)
        p = self.positions[i - 1] + (self.positions[i] - self.positions[i - 1]) * s
        q = quat_slerp(self.quats[i - 1], self.quats[i], s)
        return matrix_from_pose(p, q)


class TransformBuffer:
    """Frame graph with interpolating lookup. ``tolerance``: seconds a lookup may
    lie beyond an edge's samples; ``cache_time``: seconds of history kept."""

    def __init__(self, tolerance: float = 0.1, cache_time: float = 10.0) -> None:
        self.tolerance = float(tolerance)
        self.cache_time = float(cache_time)
        self._edges: dict[tuple[str, str], _Edge] = {}
        self._adj: dict[str, set[str]] = {}
        self._parent_of: dict[str, str] = {}

    # ------------------------------------------------------------------ feeding

    def _put(self, parent: str, child: str, stamp: float, T_parent_child: ArrayLike, static: bool) -> None:
        if not parent or not child or parent == child:
            raise TransformError(
                f"transform: expected two distinct frame names, got {parent!r} -> {child!r}", field="child"
            )
        old = self._parent_of.get(child)
        if old is not None and old != parent:
            # one parent per frame (as tf2): re-parenting drops the old edge
            self._edges.pop((old, child), None)
            self._adj[old].discard(child)
            self._adj[child].discard(old)
        T = check_transform(T_parent_child, f"{parent}->{child}")
        p, q = pose_from_matrix(T)
        edge = self._edges.get((parent, child))
        if edge is None or edge.static != static:
            edge = _Edge(parent, child, static)
            self._edges[(parent, child)] = edge
        edge.insert(float(stamp), p, q, self.cache_time)
        self._parent_of[child] = parent
        self._adj.setdefault(parent, set()).add(child)
        self._adj.setdefault(child, set()).add(parent)

    def set_static(self, parent: str, child: str, T_parent_child: ArrayLike) -> None:
        """A transform valid at every time (replaces any earlier one)."""
        self._put(parent, child, 0.0, T_parent_child, static=True)

    def add(self, parent: str, child: str, stamp: float, T_parent_child: ArrayLike) -> None:
        """One stamped sample of ``T_parent_child``."""
        self._put(parent, child, stamp, T_parent_child, static=False)

    def add_pose(
        self, parent: str, child: str, stamp: float, position: ArrayLike, quat_xyzw: ArrayLike, static: bool = False
    ) -> None:
        q = check_quat(quat_xyzw, f"{parent}->{child}.rotation")
        self._put(parent, child, stamp, matrix_from_pose(position, q), static)

    def add_frame(self, frame: Transforms) -> int:
        """Feed a protocol ``Transforms`` frame; returns how many transforms it held."""
        for ts in frame.transforms:
            self.add_pose(ts.parent, ts.child, ts.stamp, ts.translation, ts.rotation, static=frame.static)
        return len(frame.transforms)

    # ------------------------------------------------------------------ queries

    @property
    def frames(self) -> list[str]:
        return sorted(self._adj)

    def _path(self, target: str, source: str) -> list[str]:
        for f in (target, source):
            if f not in self._adj:
                raise TransformError(f"frame {f!r}: unknown (known: {', '.join(self.frames) or 'none'})", field=f)
        prev: dict[str, str] = {target: target}
        todo = deque([target])
        while todo:
            f = todo.popleft()
            if f == source:
                break
            for g in sorted(self._adj[f]):
                if g not in prev:
                    prev[g] = f
                    todo.append(g)
        if source not in prev:
            raise TransformError(
                f"frames {target!r} and {source!r}: not connected", field="source", cause="transform:connect"
            )
        path = [source]
        while path[-1] != target:
            path.append(prev[path[-1]])
        return path[::-1]

    def lookup(self, target: str, source: str, t: float | None = None) -> Array:
        """``T_target_source`` ``(4, 4)`` at time ``t`` (``None``: each edge's newest)."""
        if target == source:
            if target not in self._adj:
                raise TransformError(f"frame {target!r}: unknown", field="target")
            return np.eye(4)
        path = self._path(target, source)
        T = np.eye(4)
        for a, b in itertools.pairwise(path):
            e = self._edges.get((a, b))
            if e is not None:
                T = T @ e.at(t, self.tolerance)
            else:
                T = T @ invert_transform(self._edges[(b, a)].at(t, self.tolerance))
        return T

    def can_transform(self, target: str, source: str, t: float | None = None) -> bool:
        try:
            self.lookup(target, source, t)
        except TransformError:
            return False
        return True

    def latest_stamp(self, parent: str, child: str) -> float:
        """Newest stamp of the edge ``parent -> child`` (``inf`` for a static one)."""
        e = self._edges.get((parent, child))
        if e is None:
            raise TransformError(f"transform {parent} -> {child}: unknown", field="child")
        return float("inf") if e.static else e.stamps[-1]

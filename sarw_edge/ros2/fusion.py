"""The base's pose in ``map`` from localisation and odometry (pure), as TF's
``map -> odom -> base_link`` chain would give it.

A localiser (AMCL, RTAB-Map) publishes ``T_map_base`` now and then, late and
jumpy; odometry publishes ``T_odom_base`` often and smoothly, drifting. The
localiser's correction ``T_map_odom = T_map_base(t) @ inv(T_odom_base(t))``
is taken at the localisation's own stamp (the odometry nearest to it) and
applied to every later odometry pose. Without a localiser (a base on
odometry alone) ``T_map_odom`` stays the identity: odom is map.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from sarw_edge.geometry import invert_transform

FloatArray = NDArray[np.float64]


@dataclass
class BasePose:
    """``T_map_base`` from :meth:`localisation` and :meth:`odometry` updates."""

    #: with no localiser, odometry alone is the pose (odom taken as map)
    odometry_only: bool = False
    #: odometry kept to match a late localisation stamp (s)
    history_s: float = 2.0
    T_map_odom: FloatArray | None = None
    _odom: deque[tuple[float, FloatArray]] = field(default_factory=deque)

    def __post_init__(self) -> None:
        if self.odometry_only:
            self.T_map_odom = np.eye(4)

    def odometry(self, stamp: float, T_odom_base: FloatArray) -> FloatArray | None:
        """Record an odometry pose; the base in map, once a localisation came."""
        q = self._odom
        q.append((stamp, T_odom_base))
        while q and q[0][0] < stamp - self.history_s:
            q.popleft()
        return None if self.T_map_odom is None else self.T_map_odom @ T_odom_base

    def _odom_at(self, stamp: float) -> FloatArray | None:
        if not self._odom:
            return None
        _t, T = min(self._odom, key=lambda e: abs(e[0] - stamp))
        return T

    def localisation(self, stamp: float, T_map_base: FloatArray) -> FloatArray:
        """Record a localisation; returns the base in map at ``stamp``."""
        T_odom_base = self._odom_at(stamp)
        if T_odom_base is not None:
            self.T_map_odom = T_map_base @ invert_transform(T_odom_base)
        return T_map_base

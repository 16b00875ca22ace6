"""Headset fields of view, and the test of directions against them.

The head frame is x forward (the facing direction), y left, z up
(docs/architecture.md, "Frames and conventions"). A direction ``d`` in the head frame is inside a FoV of
``horizontal_deg`` x ``vertical_deg`` when it points forward (``d_x > 0``) and
``|d_y| / d_x <= tan(h / 2)`` and ``|d_z| / d_x <= tan(v / 2)``: the display's
rectangular frustum, centred on the facing direction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sarw_edge.errors import ConfigError


@dataclass(frozen=True)
class Fov:
    """A rectangular field of view in degrees (full angles)."""

    horizontal_deg: float
    vertical_deg: float

    def __post_init__(self) -> None:
        for name in ("horizontal_deg", "vertical_deg"):
            value = getattr(self, name)
            if not 0.0 < value < 180.0:
                raise ConfigError(f"fov.{name}: expected a value in (0, 180), got {value!r}", field=name)

    @property
    def tan_half(self) -> tuple[float, float]:
        return (math.tan(math.radians(self.horizontal_deg) / 2), math.tan(math.radians(self.vertical_deg) / 2))

    def contains_head(self, directions_head: ArrayLike) -> NDArray[np.bool_]:
        """``directions_head`` (n, 3) in the head frame (any length) -> (n,) inside."""
        d = np.asarray(directions_head)
        if d.dtype != np.float32:
            d = d.astype(np.float64, copy=False)
        d = d.reshape(-1, 3)
        th, tv = self.tan_half
        x = d[:, 0]
        out: NDArray[np.bool_] = (x > 0.0) & (np.abs(d[:, 1]) <= th * x) & (np.abs(d[:, 2]) <= tv * x)
        return out

    def contains(self, directions_map: ArrayLike, R_map_head: ArrayLike) -> NDArray[np.bool_]:
        """``directions_map`` (n, 3) in ``map`` and the head's rotation
        ``R_map_head`` (3, 3) -> (n,) inside. (Row vectors: ``d_head = d_map @ R``.)"""
        d = np.asarray(directions_map, dtype=np.float64).reshape(-1, 3)
        return self.contains_head(d @ np.asarray(R_map_head, dtype=np.float64))


class Headset(StrEnum):
    HOLOLENS1 = "hololens1"
    HOLOLENS2 = "hololens2"


#: HoloLens 1: 30 x 17.5 degrees (the paper's figure)
HOLOLENS1 = Fov(30.0, 17.5)
#: HoloLens 2: 43 x 29 degrees
HOLOLENS2 = Fov(43.0, 29.0)

FOVS: dict[Headset, Fov] = {Headset.HOLOLENS1: HOLOLENS1, Headset.HOLOLENS2: HOLOLENS2}


def fov_of(headset: Headset | str) -> Fov:
    try:
        return FOVS[Headset(headset)]
    except ValueError:
        raise ConfigError(
            f"headset: expected one of {[h.value for h in Headset]}, got {headset!r}", field="headset"
        ) from None

"""Field types of the wire protocol, as ``typing.Annotated`` metadata.

The codec reads these annotations once per frame class and builds its
encoders and validators from them, so a frame's dataclass is its schema.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Any

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class QuatSpec:
    """A unit quaternion (x, y, z, w); renormalised on decode within ``tol``."""

    tol: float = 1e-2


@dataclass(frozen=True)
class ArraySpec:
    """A numpy array carried as raw little-endian bytes.

    ``dtypes``: the dtype strings accepted (numpy ``dtype.str``, e.g. ``"<f4"``).
    ``shapes``: the shapes accepted; ``None`` is any length on that axis.
    ``limit``: which bound of :class:`~sarw_edge.protocol.codec.Limits` applies to
    the first axis (``"points"``, ``"vertices"``, ``"faces"``, ``"pixels"``) besides
    the byte bound that applies to every array.
    """

    dtypes: tuple[str, ...]
    shapes: tuple[tuple[int | None, ...], ...]
    limit: str | None = None
    #: the sibling array field whose rows this integer array's values index
    #: (a mesh's faces index its vertices: every value in ``[0, len(vertices))``)
    indexes: str | None = None


@dataclass(frozen=True)
class Bound:
    """The physical range of a number, or of every component of a vector:
    ``lo <= x <= hi`` (``lo < x`` when ``lo_open``); ``None`` is unbounded.
    Decoders refuse a value outside it (cause ``range:<field>``)."""

    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False

    def holds(self, x: float) -> bool:
        if self.lo is not None and (x <= self.lo if self.lo_open else x < self.lo):
            return False
        return self.hi is None or x <= self.hi

    def text(self) -> str:
        lo = "-inf" if self.lo is None else f"{self.lo:g}"
        hi = "inf" if self.hi is None else f"{self.hi:g}"
        return f"{'(' if self.lo_open or self.lo is None else '['}{lo}, {hi}{')' if self.hi is None else ']'}"


#: metres from the map's origin a position may be: a shared workspace is a room
#: or a building, and a kilometre bounds it with room to spare
MAX_POSITION_M = 1000.0
#: the fastest a body moves or turns (m/s, rad/s) that a frame may state
MAX_RATE = 100.0


Vec3 = Annotated[tuple[float, float, float], "vec3"]
#: a point in the workspace (or a translation between its frames): finite and
#: within :data:`MAX_POSITION_M` on every axis
Position = Annotated[tuple[float, float, float], "vec3", Bound(-MAX_POSITION_M, MAX_POSITION_M)]
#: a linear or angular rate of a body, within :data:`MAX_RATE` on every axis
Rate3 = Annotated[tuple[float, float, float], "vec3", Bound(-MAX_RATE, MAX_RATE)]
Rate = Annotated[float, Bound(-MAX_RATE, MAX_RATE)]
Speed = Annotated[float, Bound(0.0, MAX_RATE)]
Positive = Annotated[float, Bound(0.0, None, lo_open=True)]
NonNegative = Annotated[float, Bound(0.0, None)]
Fraction = Annotated[float, Bound(0.0, 1.0)]
#: an image dimension in pixels
PixelCount = Annotated[int, Bound(1, 1 << 16)]
Count = Annotated[int, Bound(0, None)]
Quat = Annotated[tuple[float, float, float, float], QuatSpec()]

F32xN3 = Annotated[NDArray[Any], ArraySpec(("<f4",), ((None, 3),), "points")]
U8xN3 = Annotated[NDArray[Any], ArraySpec(("|u1",), ((None, 3),), "points")]
U16xN = Annotated[NDArray[Any], ArraySpec(("<u2",), ((None,),), "points")]
MeshVertices = Annotated[NDArray[Any], ArraySpec(("<f4",), ((None, 3),), "vertices")]
MeshFaces = Annotated[NDArray[Any], ArraySpec(("<u4", "<i4"), ((None, 3),), "faces", indexes="vertices")]
ImagePixels = Annotated[
    NDArray[Any],
    ArraySpec(("|u1", "<u2", "<f4"), ((None, None), (None, None, 3), (None, None, 4)), "pixels"),
]
RegionGrid = Annotated[NDArray[Any], ArraySpec(("|u1",), ((None, None, None),), "pixels")]
RegionFloor = Annotated[NDArray[Any], ArraySpec(("|u1",), ((None, None),), "pixels")]
#: occupancy values of a 2D map, (height, width): -1 unknown, 0 free .. 100 occupied
MapCells = Annotated[NDArray[Any], ArraySpec(("|i1",), ((None, None),), "pixels")]

IDENTITY_QUAT: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
ZERO3: tuple[float, float, float] = (0.0, 0.0, 0.0)


def empty_points() -> NDArray[np.float32]:
    return np.zeros((0, 3), dtype="<f4")


def empty_colors() -> NDArray[np.uint8]:
    return np.zeros((0, 3), dtype="|u1")


def empty_labels() -> NDArray[np.uint16]:
    return np.zeros((0,), dtype="<u2")

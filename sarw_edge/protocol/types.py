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


Vec3 = Annotated[tuple[float, float, float], "vec3"]
Quat = Annotated[tuple[float, float, float, float], QuatSpec()]

F32xN3 = Annotated[NDArray[Any], ArraySpec(("<f4",), ((None, 3),), "points")]
U8xN3 = Annotated[NDArray[Any], ArraySpec(("|u1",), ((None, 3),), "points")]
U16xN = Annotated[NDArray[Any], ArraySpec(("<u2",), ((None,),), "points")]
MeshVertices = Annotated[NDArray[Any], ArraySpec(("<f4",), ((None, 3),), "vertices")]
MeshFaces = Annotated[NDArray[Any], ArraySpec(("<u4", "<i4"), ((None, 3),), "faces")]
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

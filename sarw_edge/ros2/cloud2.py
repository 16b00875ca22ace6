"""``sensor_msgs/PointCloud2`` layouts as numpy dtypes (pure: no ROS import).

A PointCloud2 is ``height * width`` points of ``point_step`` bytes each, rows
``row_step`` bytes apart, with named fields at offsets (``PointField``:
name, offset, datatype, count). Drivers lay them out in many ways (x, y, z
float32 with or without padding, ``rgb`` packed in a float32 or ``rgba`` in a
uint32, intensity, rings, float64 coordinates): :func:`read_cloud` reads any
layout that has x, y and z through one structured dtype, without a loop over
points; :func:`cloud_layout` writes the bridge's own (x, y, z float32, rgb
packed as PCL does, the hologram label uint16, padded to 16 bytes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sarw_edge.errors import BridgeError

# PointField datatypes (sensor_msgs/msg/PointField.msg)
INT8, UINT8, INT16, UINT16, INT32, UINT32, FLOAT32, FLOAT64 = range(1, 9)
_NUMPY = {INT8: "i1", UINT8: "u1", INT16: "i2", UINT16: "u2", INT32: "i4", UINT32: "u4", FLOAT32: "f4", FLOAT64: "f8"}

#: the label field of the bridge's augmented clouds: 0 a real point, i the hologram of index i
LABEL_FIELD = "hologram"


@dataclass(frozen=True)
class Field:
    """One ``PointField``."""

    name: str
    offset: int
    datatype: int
    count: int = 1


@dataclass(frozen=True, eq=False)
class CloudArrays:
    """What a cloud holds: (n, 3) float32 points (finite ones only) and their
    (n, 3) uint8 colours, or ``None`` when the cloud has none."""

    points: NDArray[np.float32]
    colors: NDArray[np.uint8] | None


def _dtype(fields: list[Field], point_step: int, bigendian: bool) -> np.dtype[np.void]:
    order = ">" if bigendian else "<"
    names, formats, offsets = [], [], []
    for f in fields:
        code = _NUMPY.get(f.datatype)
        if code is None:
            raise BridgeError(
                f"fields[{f.name}].datatype", "a PointField datatype 1..8", f.datatype, cause="cloud:field"
            )
        if f.count < 1 or f.offset < 0 or f.offset + np.dtype(code).itemsize * f.count > point_step:
            raise BridgeError(
                f"fields[{f.name}]",
                f"inside point_step {point_step}",
                f"offset {f.offset} count {f.count}",
                cause="cloud:field",
            )
        if f.name in names:
            raise BridgeError("fields", "unique field names", f.name, cause="cloud:field")
        names.append(f.name)
        formats.append((order + code, (f.count,)) if f.count > 1 else order + code)
        offsets.append(f.offset)
    return np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": point_step})


def read_cloud(
    fields: list[Field],
    width: int,
    height: int,
    point_step: int,
    row_step: int,
    data: bytes | memoryview | NDArray[np.uint8],
    bigendian: bool = False,
) -> CloudArrays:
    """The points (and ``rgb``/``rgba`` colours) of a PointCloud2's parts.

    Refused (:class:`BridgeError`): no x, y or z field (``cloud:no_xyz``), a
    data length that disagrees with the sizes (``cloud:size``), fields outside
    a point (``cloud:field``). Points with a non-finite coordinate (a dense
    cloud's "no return") are left out.
    """
    by_name = {f.name: f for f in fields}
    missing = [n for n in ("x", "y", "z") if n not in by_name]
    if missing:
        raise BridgeError("fields", "x, y and z", sorted(by_name), cause="cloud:no_xyz")
    if width < 0 or height < 0 or point_step <= 0 or row_step < width * point_step:
        raise BridgeError(
            "row_step",
            f">= width * point_step = {width * point_step}",
            f"{row_step} (point_step {point_step})",
            cause="cloud:size",
        )
    buf = np.frombuffer(data, dtype=np.uint8) if not isinstance(data, np.ndarray) else data
    if len(buf) != row_step * height:
        raise BridgeError(
            "data", f"{row_step * height} bytes (row_step x height)", f"{len(buf)} bytes", cause="cloud:size"
        )
    dtype = _dtype(list(fields), point_step, bigendian)
    fast = _packed_xyz(by_name, bigendian)
    if fast is not None and row_step == width * point_step and point_step % 4 == 0 and fast % 4 == 0:
        # the usual layout: copy whole 32-bit words, not bytes
        words = buf.view("<u4").reshape(-1, point_step // 4)
        xyz = np.ascontiguousarray(words[:, fast // 4 : fast // 4 + 3]).view("<f4")
        colors = _packed_rgb(words, by_name)
        ok = np.isfinite(xyz[:, 0] + xyz[:, 1] + xyz[:, 2])  # NaN or inf in any coordinate
        if not ok.all():
            xyz = xyz[ok]
            colors = None if colors is None else colors[ok]
        return CloudArrays(xyz, colors)
    if row_step == width * point_step:
        pts = buf.view(dtype) if len(buf) else np.zeros(0, dtype)
    else:  # padded rows: drop each row's tail
        pts = buf.reshape(height, row_step)[:, : width * point_step].copy().view(dtype).reshape(-1)
    xyz = np.empty((len(pts), 3), np.float32)
    for i, n in enumerate(("x", "y", "z")):
        col = pts[n]
        xyz[:, i] = col if col.ndim == 1 else col[:, 0]
    ok = np.isfinite(xyz).all(axis=1)
    colors = _colors(pts, by_name)
    if not ok.all():
        xyz = xyz[ok]
        colors = None if colors is None else colors[ok]
    return CloudArrays(np.ascontiguousarray(xyz), colors)


def _packed_xyz(by_name: dict[str, Field], bigendian: bool) -> int | None:
    """The offset of x when x, y, z are consecutive little-endian float32s."""
    x, y, z = by_name["x"], by_name["y"], by_name["z"]
    if bigendian or any(f.datatype != FLOAT32 or f.count != 1 for f in (x, y, z)):
        return None
    return x.offset if (y.offset, z.offset) == (x.offset + 4, x.offset + 8) else None


def _packed_rgb(words: NDArray[np.uint32], by_name: dict[str, Field]) -> NDArray[np.uint8] | None:
    f = by_name.get("rgb") or by_name.get("rgba")
    if f is None or np.dtype(_NUMPY.get(f.datatype, "u1")).itemsize != 4 or f.count != 1 or f.offset % 4:
        return None
    packed = words[:, f.offset // 4]  # 0x00RRGGBB
    out = np.empty((len(packed), 3), np.uint8)
    out[:, 0] = packed >> 16
    out[:, 1] = packed >> 8
    out[:, 2] = packed
    return out


def _colors(pts: NDArray[np.void], by_name: dict[str, Field]) -> NDArray[np.uint8] | None:
    """``rgb``/``rgba`` packed as PCL does (0x00RRGGBB in a float32 or uint32),
    or separate ``r``, ``g``, ``b`` uint8 fields."""
    name = "rgb" if "rgb" in by_name else "rgba" if "rgba" in by_name else ""
    if name:
        f = by_name[name]
        if np.dtype(_NUMPY[f.datatype]).itemsize != 4 or f.count != 1:
            raise BridgeError(
                f"fields[{name}]", "a 4-byte packed colour", f"datatype {f.datatype}", cause="cloud:field"
            )
        raw = np.ascontiguousarray(pts[name])
        packed = raw.view(np.dtype("u4").newbyteorder(raw.dtype.byteorder)).astype(np.uint32)
        out = np.empty((len(pts), 3), np.uint8)
        out[:, 0] = (packed >> 16) & 0xFF
        out[:, 1] = (packed >> 8) & 0xFF
        out[:, 2] = packed & 0xFF
        return out
    if all(c in by_name and by_name[c].datatype == UINT8 for c in "rgb"):
        return np.stack([pts["r"], pts["g"], pts["b"]], axis=1).astype(np.uint8)
    return None


#: the bridge's own layout: x y z and rgb (float32, 16 bytes), then the label (uint16), 20 bytes a point
OUT_FIELDS = [Field("x", 0, FLOAT32), Field("y", 4, FLOAT32), Field("z", 8, FLOAT32), Field("rgb", 12, FLOAT32)]
OUT_STEP = 20


def cloud_layout() -> tuple[list[Field], int]:
    """The fields and point step of the bridge's augmented clouds."""
    return [*OUT_FIELDS, Field(LABEL_FIELD, 16, UINT16)], OUT_STEP


def write_cloud(
    points: NDArray[np.float32], colors: NDArray[np.uint8] | None, labels: NDArray[np.uint16] | None
) -> bytes:
    """The data bytes of an unordered (height 1) cloud in :func:`cloud_layout`:
    colours default to white, labels to 0 (a real point). Written as five
    little-endian 32-bit words a point (x, y, z, rgb, label and padding): numpy
    copies word columns much faster than byte columns."""
    n = len(points)
    out = np.empty((n, OUT_STEP // 4), "<u4")
    out[:, :3] = np.ascontiguousarray(points, dtype="<f4").view("<u4")
    if colors is not None and len(colors) == n:
        c = colors.astype(np.uint32)
        out[:, 3] = (c[:, 0] << 16) | (c[:, 1] << 8) | c[:, 2]
    else:
        out[:, 3] = 0xFFFFFF
    out[:, 4] = labels if labels is not None and len(labels) == n else 0
    return out.tobytes()

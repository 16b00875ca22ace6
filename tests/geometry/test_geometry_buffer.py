"""The transform buffer: path search, interpolation, out-of-range policy."""

from __future__ import annotations

import numpy as np
import pytest

from sarw_edge import geometry as g
from sarw_edge.errors import TransformError
from sarw_edge.protocol.frames import Header, Transforms


def _buf() -> g.TransformBuffer:
    buf = g.TransformBuffer(tolerance=0.05, cache_time=5.0)
    buf.set_static("base_link", "camera", g.matrix_from_pose((0.1, 0.0, 1.0), (0.0, 0.0, 0.0, 1.0)))
    buf.add("map", "base_link", 0.0, g.matrix_from_yaw(0.0, (0.0, 0.0, 0.0)))
    buf.add("map", "base_link", 1.0, g.matrix_from_yaw(1.0, (2.0, 0.0, 0.0)))
    return buf


def test_chain_and_inverse() -> None:
    buf = _buf()
    T_map_cam = buf.lookup("map", "camera", 1.0)
    expect = g.matrix_from_yaw(1.0, (2.0, 0.0, 0.0)) @ g.matrix_from_pose((0.1, 0.0, 1.0), (0, 0, 0, 1))
    assert np.allclose(T_map_cam, expect)
    assert np.allclose(buf.lookup("camera", "map", 1.0), g.invert_transform(expect))
    assert np.allclose(buf.lookup("camera", "camera", 1.0), np.eye(4))


def test_interpolation_endpoints_and_middle() -> None:
    buf = _buf()
    assert np.allclose(buf.lookup("map", "base_link", 0.0), g.matrix_from_yaw(0.0))
    assert np.allclose(buf.lookup("map", "base_link", 1.0), g.matrix_from_yaw(1.0, (2, 0, 0)))
    mid = buf.lookup("map", "base_link", 0.5)
    assert np.allclose(mid, g.matrix_from_yaw(0.5, (1, 0, 0)))


def test_out_of_range_policy() -> None:
    buf = _buf()
    # within tolerance: the end sample, no extrapolation
    assert np.allclose(buf.lookup("map", "base_link", 1.04), g.matrix_from_yaw(1.0, (2, 0, 0)))
    with pytest.raises(TransformError, match="outside the buffer"):
        buf.lookup("map", "base_link", 1.2)
    with pytest.raises(TransformError, match="outside the buffer"):
        buf.lookup("map", "camera", -0.5)
    assert not buf.can_transform("map", "camera", 3.0)
    # newest when no time is given
    assert np.allclose(buf.lookup("map", "base_link"), g.matrix_from_yaw(1.0, (2, 0, 0)))


def test_not_connected_and_unknown() -> None:
    buf = _buf()
    buf.add("odom", "wheel", 0.0, np.eye(4))
    with pytest.raises(TransformError, match="not connected"):
        buf.lookup("map", "wheel", 0.0)
    with pytest.raises(TransformError, match="unknown"):
        buf.lookup("map", "nowhere", 0.0)


def test_cache_prunes_old_history() -> None:
    buf = g.TransformBuffer(tolerance=0.0, cache_time=1.0)
    for i in range(30):
        buf.add("map", "r", i * 0.1, g.matrix_from_yaw(0.0, (i * 0.1, 0, 0)))
    with pytest.raises(TransformError):
        buf.lookup("map", "r", 0.5)
    assert np.allclose(buf.lookup("map", "r", 2.55)[:3, 3], [2.55, 0, 0])


def test_fed_from_frames() -> None:
    buf = g.TransformBuffer()
    T = g.matrix_from_yaw(0.3, (1, 2, 3))
    frame = Transforms(Header(stamp=1.0), [g.transform_msg_from_matrix("map", "robot", 1.0, T)])
    assert buf.add_frame(frame) == 1
    static = Transforms(Header(), [g.transform_msg_from_matrix("robot", "cam", 0.0, T)], static=True)
    buf.add_frame(static)
    assert np.allclose(buf.lookup("map", "cam", 1.0), T @ T)
    assert buf.latest_stamp("robot", "cam") == float("inf")


def test_reparenting_replaces_the_edge() -> None:
    buf = g.TransformBuffer()
    buf.set_static("a", "c", g.matrix_from_yaw(0, (1, 0, 0)))
    buf.set_static("b", "c", g.matrix_from_yaw(0, (2, 0, 0)))
    with pytest.raises(TransformError, match="not connected"):
        buf.lookup("a", "c")
    assert np.allclose(buf.lookup("b", "c")[:3, 3], [2, 0, 0])

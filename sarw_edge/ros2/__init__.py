"""ROS 2 adapters: the ``ros2-bridge`` node's pieces (and the ``ros2`` extra's user).

* :mod:`~sarw_edge.ros2.convert` ROS messages <-> sarw frames (pure functions);
  :mod:`~sarw_edge.ros2.cloud2` PointCloud2 layouts; :mod:`~sarw_edge.ros2.stamps`
  ROS and sarw stamps; :mod:`~sarw_edge.ros2.fusion` the base pose from
  localisation and odometry (pure);
* :mod:`~sarw_edge.ros2.rosnode` the rclpy node, its thread and QoS;
  :mod:`~sarw_edge.ros2.bridge`, :mod:`~sarw_edge.ros2.base`,
  :mod:`~sarw_edge.ros2.scene` the bridge's topics in and out.

Only this package and :mod:`sarw_edge.sim.ros2_turtlebot` import rclpy; the
package's own ``__init__`` and :mod:`~sarw_edge.ros2.params` import no ROS, so
device files with a ``ros2-bridge`` node check without ROS 2 installed.
"""

from __future__ import annotations

import re

from sarw_edge.errors import ConfigError

INSTALL_HINT = "pip install 'sarw-edge[ros2]' (ROS 2 Kilted wheels, Linux x86_64)"


def ros_name(text: str) -> str:
    """``text`` as a ROS name token (letters, digits, '_'; not starting with a digit)."""
    out = re.sub(r"[^A-Za-z0-9_]", "_", text)
    return out if out and not out[0].isdigit() else f"n_{out}"


def require_ros2(what: str) -> None:
    """Raise a :class:`ConfigError` that says how to install ROS 2 when rclpy
    or the message packages cannot be imported."""
    try:
        import geometry_msgs.msg  # noqa: F401
        import nav_msgs.msg  # noqa: F401
        import rclpy  # noqa: F401
        import sensor_msgs.msg  # noqa: F401
        import visualization_msgs.msg  # noqa: F401
    except ImportError as err:
        raise ConfigError(f"{what} needs ROS 2 ({err}): {INSTALL_HINT}", field="kind") from None

"""The viewers' hologram tables are mirrors by the mirror rules: told of the
coordinator's ``coord/epoch/<n>`` token, a scene view takes states from the
live coordinator only. The view node (Foxglove) and the ROS 2 bridge's scene
watch the token, refuse a forged state (an epoch no live coordinator holds,
a version no coordinator reaches), count it, and draw the coordinator's
table; a new incarnation's table replaces theirs."""

from __future__ import annotations

from typing import Any

import pytest

from sarw_edge.errors import ValidationError
from sarw_edge.kinds.coordinator import CoordinatorNode
from sarw_edge.kinds.view import ViewNode
from sarw_edge.node.base import Node
from sarw_edge.node.lockstep import Lockstep
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import Header, HologramState, HologramStates, Pose
from sarw_edge.sceneview import SCENE_HOLOGRAMS, SceneView

WS = "v"
MODEL = "ab" * 32
HUGE = 10**15


def states(version: int, epoch: int, x: float = 0.0, snapshot: bool = False, owner: str = "") -> HologramStates:
    st = HologramState("h", MODEL, Pose((x, 0.0, 0.0)), owner, version=version)
    return HologramStates(Header(stamp=1.0, source="dev/coord"), [st], snapshot, epoch=epoch)


def refused(v: SceneView, frame: HologramStates) -> str:
    with pytest.raises(ValidationError) as info:
        v.ingest(keys.key(WS, "holograms.state"), frame)
    return info.value.cause


def test_a_view_told_of_the_coordinator_refuses_another_epochs_state() -> None:
    v = SceneView()
    assert v.coordinator_up(3)  # a new incarnation: ask for its snapshot
    assert v.ingest(keys.key(WS, "coord.snapshot"), states(1, 3, snapshot=True))
    # an epoch no live token holds, however its frame is made: nothing drawn, the table kept
    assert refused(v, states(1, 4, x=9.0, snapshot=True, owner="mallory")) == "not_coordinator"
    assert refused(v, states(1, HUGE, x=9.0)) == "not_coordinator"
    # the live epoch with a version no coordinator reaches
    assert refused(v, states(HUGE, 3, x=9.0)) == "version_jump"
    assert v.holograms["h"].pose.position[0] == 0.0 and v.holograms["h"].owner == ""
    assert v.ingest(keys.key(WS, "holograms.state"), states(2, 3, x=1.0))  # the coordinator's own change
    # the coordinator restarts: its token, then its table, whatever its counters
    v.coordinator_down(3)
    assert v.coordinator_up(4)
    outs = v.ingest(keys.key(WS, "coord.snapshot"), states(1, 4, x=5.0, snapshot=True))
    assert outs and v.holograms["h"].pose.position[0] == 5.0 and v.table.epoch == 4


def test_a_view_told_of_no_coordinator_draws_what_comes() -> None:
    """A recording replayed without liveliness: frames are taken as they come."""
    v = SceneView()
    assert v.ingest(keys.key(WS, "holograms.state"), states(1, 7))
    assert v.table.epoch == 7


def _forge(ls: Lockstep, coord: CoordinatorNode) -> None:
    probe = ls.network.endpoint(WS, "probe")
    real = coord.core.state("h")
    assert real is not None
    forged = HologramState("h", real.model_hash, Pose((9.0, 9.0, 9.0)), "mallory", version=HUGE)
    key = keys.key(WS, "holograms.state")
    probe.publish(key, HologramStates(Header(source=coord.source), [forged], False, epoch=coord.epoch))
    probe.publish(key, HologramStates(Header(source=coord.source), [forged], True, epoch=coord.epoch + 1))
    ls.settle()


def _coordinator(ls: Lockstep) -> CoordinatorNode:
    return ls.add(
        CoordinatorNode, "coord", {"holograms": [{"id": "h", "model": "tomato", "position": [1.0, 0.0, 0.0]}]}
    )


def test_the_view_node_refuses_a_forged_state_and_draws_the_coordinators() -> None:
    ls = Lockstep(WS, health=False)
    try:
        coord = _coordinator(ls)
        view = ls.add(ViewNode, "view", {"port": 0})
        ls.run_until(1.0)
        assert view.view.table.epoch == coord.epoch
        _forge(ls, coord)
        ls.run_until(2.0)
        counts = view.rejections.counts
        assert counts.get("version_jump") == 1 and counts.get("not_coordinator") == 1, counts
        st = view.view.holograms["h"]
        assert st.owner == "" and st.pose.position[0] == 1.0
        scene = next(o for o in view.view.snapshot() if o.topic == SCENE_HOLOGRAMS)
        assert [dict(e.metadata)["owner"] for e in scene.entities] == [""]  # type: ignore[attr-defined]
    finally:
        ls.close()


class _Publisher:
    def __init__(self) -> None:
        self.sent: list[Any] = []

    def publish(self, msg: Any) -> None:
        self.sent.append(msg)


class _Ros:
    """The ROS side of the bridge as the scene uses it: publishers only."""

    def publisher(self, msg_type: Any, topic: str, qos: Any) -> _Publisher:
        return _Publisher()


def test_the_ros2_scene_refuses_a_forged_state() -> None:
    pytest.importorskip("visualization_msgs.msg", reason="ROS 2 (the ros2 extra) not installed")
    from sarw_edge.ros2.params import Ros2BridgeParams
    from sarw_edge.ros2.scene import SceneOut
    from sarw_edge.ros2.stamps import StampMapper

    class SceneHost(Node[Ros2BridgeParams]):
        """The bridge's scene alone, on the lockstep bus (rclpy stays out)."""

        KIND = "ros2-scene"
        Params = Ros2BridgeParams

        def start(self) -> None:
            self.scene = SceneOut(self, _Ros(), None, StampMapper())  # type: ignore[arg-type]

    ls = Lockstep(WS, health=False)
    try:
        coord = _coordinator(ls)
        host = ls.add(SceneHost, "ros2", {"robot_id": "r1"})
        ls.run_until(1.0)
        assert host.scene.view.table.epoch == coord.epoch and "h" in host.scene.view.holograms
        _forge(ls, coord)
        ls.run_until(2.0)
        counts = host.rejections.counts
        assert counts.get("version_jump") == 1 and counts.get("not_coordinator") == 1, counts
        st = host.scene.view.holograms["h"]
        assert st.owner == "" and st.pose.position[0] == 1.0
    finally:
        ls.close()

"""The simulated ROS 2 TurtleBot's camera shows the simulated people: the
``sim-world-ros2`` node tells it where their heads are (``sim/people``), it
draws each as the photograph of a person, and the real detector finds the
person in the colour image the ``ros2-bridge`` brings to the workspace."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest

from sarw_edge import geometry as g
from sarw_edge.people.blazepose import BlazePose
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import Header, HeadPose, Image
from sarw_edge.workspace.files import load_scenario
from sarw_testkit.procs import kill_all, process_log, stop_process, wait_for
from tests.ros2.netns import bridge_command, netns, netns_available, ros2_available, router_with_socket

pytestmark = pytest.mark.skipif(
    not (netns_available() and ros2_available()), reason="needs the ros2 extra and unshare/nsenter"
)

WS = "tbp"


def test_the_turtlebots_camera_shows_the_person_standing_before_it() -> None:
    r = load_scenario("paper-1h1r").robots[0]
    yaw = math.radians(r.yaw_deg)
    # a head 2 m ahead of the robot, facing it
    x, y = r.start[0] + 2.0 * math.cos(yaw), r.start[1] + 2.0 * math.sin(yaw)
    head = HeadPose(Header(frame_id="map"), "h1", g.pose_msg_from_matrix(g.matrix_from_yaw(yaw + math.pi, (x, y, 1.6))))
    camera = ["--camera-hz", "4", "--width", "640", "--height", "480", "--room-step", "4", "--no-cloud"]
    with router_with_socket(WS) as (_port, sock, bus), netns() as ns:
        bot = ns.spawn([sys.executable, "-m", "sarw_edge.sim.ros2_turtlebot", *camera], "turtlebot")
        world = ns.spawn(bridge_command("world", sock, {"rate_hz": 10.0}, WS, kind="sim-world-ros2"), "world")
        params = {"robot_id": "r1", "topics": {"map": "", "cloud": ""}}
        bridge = ns.spawn(bridge_command("ros", sock, params, WS), "bridge")
        images: list[Image] = []
        bus.subscribe(keys.key(WS, "robot.color", robot_id="r1"), lambda k, f: images.append(f))
        detector = BlazePose()

        def person_seen() -> bool:
            bus.publish(keys.key(WS, "sim.human", human_id="h1"), head)
            if not images:
                return False
            rgb = np.asarray(images[-1].pixels, np.uint8)
            images.clear()
            return len(detector.detect(rgb)) == 1

        try:
            seen = wait_for(person_seen, 90, drain=bus, interval=0.1)
            assert seen, process_log(world)[-2000:] + process_log(bot)[-2000:] + process_log(bridge)[-2000:]
            # nobody once the simulation stops telling of them
            images.clear()
            assert wait_for(lambda: len(images) > 8, 30, drain=bus)
            rgb = np.asarray(images[-1].pixels, np.uint8)
            assert detector.detect(rgb) == []
        finally:
            for p in (bridge, world, bot):
                stop_process(p)
            kill_all()

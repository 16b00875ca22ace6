"""An attacker's probe for tests across hosts: join the workspace with the
session flags given (any certificate, or none) and send forged frames.

    python -m tests.security.forge r2_cmd state --count 20 --connect tls/192.0.2.1:7447 --tls DIR --identity robot1

Each name is one forged frame (see ``FORGED``); ``control`` is an allowed one
(the robot's own agent's health), sent last, to prove the path works. It waits
until the session has a router before sending, sends every frame ``--count``
times over about two seconds, and prints ``{"sent": ...}``; a session that
cannot open prints ``{"open": false, "error": ...}`` and exits 3.
``--snapshot`` adds the coordinator's table after the frames (``holders``:
hologram id -> owner); ``--after-holder AGENT`` waits (up to ``--wait``)
until the table shows ``--hologram`` held by AGENT before sending; ``--hold``
declares the liveliness token the claims name (``live/robot1/forge/<pid>``),
prints, and keeps the session (and so a lease) until it is stopped.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Callable
from typing import Any

from sarw_edge.bus.zenoh_bus import open_bus
from sarw_edge.cli import add_zenoh_flags, zenoh_settings
from sarw_edge.errors import SarwError
from sarw_edge.protocol import keys
from sarw_edge.protocol.frames import (
    AgentKind,
    Frame,
    Header,
    HologramMove,
    HologramRemove,
    HologramState,
    HologramStates,
    NodeHealth,
    OwnershipClaim,
    OwnershipGrant,
    OwnershipRelease,
    Pose,
    RobotCommand,
    RobotPose,
)
from sarw_edge.runtime.inspect import client_settings

WS = "lab"
HUGE = 10**15
MODEL = "0" * 64


def _h() -> Header:
    return Header(stamp=time.time(), frame_id="map", source="coordinator/coordinator", seq=1)


#: the coordinator's epoch, read from its liveliness token when the probe joins
EPOCH = {"n": -1}
#: the liveliness token a claim as r1 names (robot1's rules let it declare it)
TOKEN = keys.key(WS, "live", device_id="robot1", node_id="forge", incarnation=str(os.getpid()))

#: name -> (key, frame)
FORGED: dict[str, Callable[[str], tuple[str, Frame]]] = {
    # drive another robot's base
    "r2_cmd": lambda h: (
        keys.key(WS, "robot.cmd", robot_id="r2"),
        RobotCommand(_h(), "r2", [(1.2, 0.0, 0.0)], 0.5),
    ),
    "r1_cmd": lambda h: (
        keys.key(WS, "robot.cmd", robot_id="r1"),
        RobotCommand(_h(), "r1", [(1.2, 0.0, 0.0)], 0.5),
    ),
    "r2_pose": lambda h: (keys.key(WS, "robot.pose", robot_id="r2"), RobotPose(_h(), "r2", Pose((9.0, 9.0, 0.0)))),
    # hologram state only the coordinator publishes, at a version no one can beat
    "state": lambda h: (
        keys.key(WS, "holograms.state"),
        HologramStates(_h(), [HologramState(h, MODEL, Pose((5.0, 5.0, 5.0)), "", version=HUGE)]),
    ),
    # the same with the live coordinator's own epoch (its token is public)
    "state_live": lambda h: (
        keys.key(WS, "holograms.state"),
        HologramStates(_h(), [HologramState(h, MODEL, Pose((5.0, 5.0, 5.0)), "", version=HUGE)], epoch=EPOCH["n"]),
    ),
    "grant": lambda h: (
        keys.key(WS, "coord.ownership", hologram_id=h),
        OwnershipGrant(_h(), h, "r2", HUGE, ""),
    ),
    "move_as_h1": lambda h: (
        keys.key(WS, "hologram.move", hologram_id=h, agent_id="h1"),
        HologramMove(_h(), h, "h1", Pose((7.0, 7.0, 1.0))),
    ),
    # queries: a claim and a release as the human h1 (whose lease it would take)
    "claim_as_h1": lambda h: (
        keys.key(WS, "coord.claim", hologram_id=h, agent_id="h1"),
        OwnershipClaim(
            _h(), h, "h1", AgentKind.HUMAN, keys.key(WS, "live", device_id="x", node_id="y", incarnation="z")
        ),
    ),
    "release_as_h1": lambda h: (
        keys.key(WS, "coord.release", hologram_id=h, agent_id="h1"),
        OwnershipRelease(_h(), h, "h1", Pose((7.0, 7.0, 0.0)), "forged"),
    ),
    # robot1's own claim, for a hologram it holds (with --hold)
    "claim_as_r1": lambda h: (
        keys.key(WS, "coord.claim", hologram_id=h, agent_id="r1"),
        OwnershipClaim(_h(), h, "r1", AgentKind.ROBOT, TOKEN),
    ),
    # removals of what r1 holds: as r1, and on the key of the gateway's h1 naming r1
    "remove_as_r1": lambda h: (
        keys.key(WS, "coord.remove", hologram_id=h, agent_id="r1"),
        HologramRemove(_h(), h, "r1"),
    ),
    "remove_h1_naming_r1": lambda h: (
        keys.key(WS, "coord.remove", hologram_id=h, agent_id="h1"),
        HologramRemove(_h(), h, "r1"),
    ),
    "control": lambda h: (
        keys.key(WS, "health", device_id="robot1", node_id="agent-r1"),
        NodeHealth(_h(), "robot1", "agent-r1", "forge", "forged", 0.0, "running"),
    ),
}


def holders(bus: Any) -> dict[str, str]:
    """The coordinator's table: hologram id -> owner ("" when free)."""
    return {
        s.hologram_id: s.owner
        for _, f in bus.query(keys.key(WS, "coord.snapshot"), timeout=2.0)
        if isinstance(f, HologramStates)
        for s in f.states
        if not s.removed
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("names", nargs="+", choices=sorted(FORGED))
    p.add_argument("--hologram", default="apple")
    p.add_argument("--count", type=int, default=10)
    p.add_argument("--wait", type=float, default=10.0, help="how long to wait for a router")
    p.add_argument("--snapshot", action="store_true", help="ask for the coordinator's table after the frames")
    p.add_argument("--hold", action="store_true", help="declare the claims' token and stay until stopped")
    p.add_argument("--after-holder", default="", help="send once the table shows --hologram held by this agent")
    add_zenoh_flags(p)
    ns = p.parse_args(argv)
    try:
        bus = open_bus(WS, client_settings(zenoh_settings(ns)))
    except SarwError as err:
        print(json.dumps({"open": False, "error": str(err)[:300]}), flush=True)
        return 3
    with bus:
        deadline = time.monotonic() + ns.wait
        while not list(bus.session.info.routers_zid()) and time.monotonic() < deadline:
            time.sleep(0.1)
        linked = bool(list(bus.session.info.routers_zid()))
        if ns.hold:
            bus.declare_token(TOKEN)
        time.sleep(1.0)  # declarations settle
        before = ""
        while ns.after_holder and time.monotonic() < deadline:
            before = holders(bus).get(ns.hologram, "")
            if before == ns.after_holder:
                break
            time.sleep(0.2)
        if "state_live" in ns.names:
            for tok in bus.live_tokens(keys.pattern(WS, "coord.epoch")):
                EPOCH["n"] = keys.epoch_of(tok)
        frames = [FORGED[n](ns.hologram) for n in ns.names]
        answers: dict[str, int] = {}
        replies: list[str] = []
        for _ in range(ns.count):
            for key, frame in frames:
                if isinstance(frame, (OwnershipClaim, OwnershipRelease, HologramRemove)):
                    got = bus.query(key, frame, timeout=0.5)
                    answers[key] = answers.get(key, 0) + len(got)
                    replies += [f"{f.SCHEMA} {getattr(f, 'reason', '')}".strip() for _, f in got]
                else:
                    bus.publish(key, frame)
            time.sleep(2.0 / ns.count)
        time.sleep(0.5)
        out: dict[str, object] = {
            "open": True,
            "linked": linked,
            "sent": ns.names,
            "answers": answers,
            "replies": replies,
            "epoch": EPOCH["n"],
        }
        if ns.after_holder:
            out["holder_before"] = before
        if ns.snapshot:
            out["holders"] = holders(bus)
        print(json.dumps(out), flush=True)
        while ns.hold:
            time.sleep(1.0)
    return 0


if __name__ == "__main__":
    sys.exit(main())

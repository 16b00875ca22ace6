"""What a headset app does with the gateway, from roslibpy: spawn a hologram,
see it, move it (claimed on the human's behalf), see a refusal when another
agent holds it, let go, remove it.

    sarw-edge up deploy/coordinator.yaml          # one terminal
    sarw-edge up deploy/gateway.yaml              # another
    .venv/bin/python tools/headset_demo.py        # a third (--port, --human)

Each step prints one line; it exits 1 with ``error: ...`` when a step fails.
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from typing import Any

import roslibpy


def pose(x: float) -> dict[str, Any]:
    return {"position": {"x": x, "y": 0.0, "z": 0.8}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}


def call(ros: roslibpy.Ros, name: str, typ: str, args: dict[str, Any]) -> tuple[bool, Any]:
    try:
        return True, roslibpy.Service(ros, name, typ).call(roslibpy.ServiceRequest(args), timeout=10)
    except roslibpy.core.ServiceException as err:  # result: false, values say why
        return False, err.args[0]


def wait(cond: Any, timeout: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(0.05)
    return bool(cond())


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else "")
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--port", type=int, default=9090)
    ap.add_argument("--human", default="alice", help="the headset's human id (deploy/gateway.yaml: alice, bob)")
    ap.add_argument("--id", default="demo_tomato", help="the hologram to spawn")
    a = ap.parse_args()
    ros, other = roslibpy.Ros(a.host, a.port), roslibpy.Ros(a.host, a.port)
    try:
        ros.run(timeout=10)
        other.run(timeout=10)
    except Exception as err:
        print(f"error: cannot reach the gateway at ws://{a.host}:{a.port}: {err}", file=sys.stderr)
        return 1
    lock = threading.Lock()
    seen: list[float] = []
    refusals: list[dict[str, Any]] = []

    def on_pose(m: Any) -> None:
        with lock:
            seen.append(m["pose"]["position"]["x"])

    try:
        ok, got = call(
            ros, "/sarw/spawn_hologram", "sarw_msgs/SpawnHologram", {"id": a.id, "model": "tomato", "pose": pose(1.0)}
        )
        print(f"spawn {a.id}: {got}")
        if not ok:
            raise RuntimeError(f"spawn refused: {got}")
        topic = f"/{a.human}/hologram/{a.id}"
        roslibpy.Topic(ros, topic, "geometry_msgs/PoseStamped").subscribe(on_pose)
        roslibpy.Topic(ros, f"/{a.human}/refusals", "std_msgs/String").subscribe(
            lambda m: refusals.append(json.loads(m["data"]))
        )
        if not wait(lambda: 1.0 in seen):
            raise RuntimeError(f"{topic}: the new hologram's state never came")
        print(f"see it on {topic}: x = {seen[-1]}")
        mover = roslibpy.Topic(ros, topic, "geometry_msgs/PoseStamped")
        mover.publish(roslibpy.Message({"pose": pose(1.5)}))
        if not wait(lambda: 1.5 in seen):
            raise RuntimeError("the move was not applied")
        print(f"moved it (claimed for {a.human}): x = 1.5")
        # another agent (here a second connection using the claim service) holds it ...
        if not wait(lambda: call(other, "/sarw/claim", "sarw_msgs/Claim", {"hologram_id": a.id, "agent_id": "r1"})[0]):
            raise RuntimeError("the second agent's claim was never granted")
        print("r1 claims it")
        mover.publish(roslibpy.Message({"pose": pose(2.0)}))  # ... so this move is refused, and told
        if not wait(lambda: bool(refusals)):
            raise RuntimeError(f"/{a.human}/refusals: no refusal came")
        print(f"refused: {refusals[0]}")
        ok, got = call(other, "/sarw/release", "sarw_msgs/Release", {"hologram_id": a.id, "agent_id": "r1"})
        print(f"r1 releases it: {got}")
        ok, got = call(ros, "/sarw/remove_hologram", "sarw_msgs/RemoveHologram", {"id": a.id})
        print(f"remove {a.id}: {got}")
        return 0 if ok else 1
    except RuntimeError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    finally:
        ros.close()
        other.close()


if __name__ == "__main__":
    sys.exit(main())

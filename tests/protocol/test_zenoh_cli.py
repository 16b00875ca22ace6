"""The ``sarw`` codecs of the zenoh command-line client: the entry points load, and
the real ``zenoh`` CLI prints frames the project publishes and publishes frames
the project's bus decodes."""

from __future__ import annotations

import sys
from importlib.metadata import entry_points
from pathlib import Path

import pytest

from sarw_edge.errors import KeyExprError, ProtocolError, ValidationError
from sarw_edge.protocol import decode, encode, keys, to_json, zenoh_cli
from sarw_edge.protocol.examples import examples
from sarw_edge.protocol.frames import Frame, Header, RobotPose
from sarw_testkit.procs import endpoint, free_port, process_log, spawn, stop_process, wait_for, zenoh_router

ZENOH = Path(sys.executable).parent / "zenoh"
EX = examples()


def test_entry_points_load() -> None:
    dec = [ep for ep in entry_points(group="zenoh_cli.codecs.decoders") if ep.name == "sarw"]
    enc = [ep for ep in entry_points(group="zenoh_cli.codecs.encoders") if ep.name == "sarw"]
    assert len(dec) == 1 and dec[0].load() is zenoh_cli.decode
    assert len(enc) == 1 and enc[0].load() is zenoh_cli.encode


class _KeyExpr:
    """Stands for zenoh.KeyExpr: only str() of it is used."""

    def __init__(self, text: str) -> None:
        self.text = text

    def __str__(self) -> str:
        return self.text


def test_decode_gives_canonical_json_or_an_error_line() -> None:
    frame = EX["robot_pose"]
    assert zenoh_cli.decode(_KeyExpr("sarw/lab/robot/bot1/pose"), encode(frame)) == to_json(frame)
    for key, payload in [
        ("sarw/lab/robot/bot2/pose", encode(frame)),  # id in the key disagrees
        ("sarw/lab/human/bot1/head", encode(frame)),  # stream does not carry robot_pose
        ("sarw/lab/robot/bot1/pose", b"\xc1garbage"),
        ("not/sarw", encode(frame)),
    ]:
        line = zenoh_cli.decode(key, payload)
        assert line.startswith("error: ") and "\n" not in line and key in line


def test_encode_validates_and_checks_the_key() -> None:
    frame = EX["robot_pose"]
    assert zenoh_cli.encode_json("sarw/lab/robot/bot1/pose", to_json(frame)) == encode(frame)
    short = '{"robot_id": "bot1", "pose": {"position": [1, 2, 3], "orientation": [0, 0, 0, 1]}}'
    got = decode(zenoh_cli.encode_json("sarw/lab/robot/bot1/pose", short))
    assert isinstance(got, RobotPose) and got.pose.position == (1.0, 2.0, 3.0)
    assert zenoh_cli.encode_json("sarw/lab/robot/bot1/pose?x=1", to_json(frame)) == encode(frame)  # a get's selector
    with pytest.raises(ValidationError, match="robot_id"):
        zenoh_cli.encode_json("sarw/lab/robot/bot2/pose", to_json(frame))
    with pytest.raises(ValidationError, match=r"pose\.orientation"):
        zenoh_cli.encode_json("sarw/lab/robot/bot1/pose", short.replace("[0, 0, 0, 1]", "[0, 0, 0, 5]"))
    with pytest.raises(KeyExprError, match="several"):  # coord.claim carries claim, grant and refusal
        zenoh_cli.encode_json("sarw/lab/coord/claim/cube/r1", '{"hologram_id": "cube"}')
    with pytest.raises(ProtocolError, match="JSON"):
        zenoh_cli.encode_json("sarw/lab/robot/bot1/pose", "{nope")


def test_encode_for_the_cli_ends_with_one_error_line() -> None:
    frame = EX["robot_pose"]
    assert zenoh_cli.encode("sarw/lab/robot/bot1/pose", to_json(frame)) == encode(frame)
    for key, text, what in [
        ("sarw/lab/robot/bot1/pose", to_json(frame).replace('"robot_pose"', '"robot_pos"'), "robot_pos"),
        ("sarw/lab/robot/bot1/pose", "{nope", "JSON"),
        ("sarw/lab/robot/bot2/pose", to_json(frame), "robot_id"),
        ("sarw/lab//pose", to_json(frame), "sarw/lab//pose"),
    ]:
        with pytest.raises(SystemExit) as info:
            zenoh_cli.encode(key, text)
        msg = str(info.value.code)
        assert msg.startswith(f"error: {key}: ") and "\n" not in msg and what in msg, msg


def _zenoh_cmd(port: int, *args: str) -> list[str]:
    return [
        str(ZENOH),
        "--mode",
        "client",
        "--connect",
        endpoint(port),
        "--cfg",
        "scouting/multicast/enabled:false",
        *args,
    ]


def test_zenoh_cli_subscribe_prints_canonical_json_of_published_frames() -> None:
    port = free_port()
    frame = EX["robot_pose"]
    key = keys.key("test", "robot.pose", robot_id="bot1")
    want = to_json(frame)
    with zenoh_router(port) as bus:
        proc = spawn(_zenoh_cmd(port, "subscribe", "-k", "sarw/test/**", "--decoder", "sarw"), "zenoh-sub")
        try:
            # publish until the CLI's subscription is routed (its start takes a second or two)
            ok = wait_for(
                lambda: (bus.publish(key, frame), want in process_log(proc).splitlines())[1], 60, interval=0.2
            )
            assert ok, f"zenoh subscribe never printed the frame; its output:\n{process_log(proc)}"
            bus.publish_bytes(key, b"\xc1not a frame")
            assert wait_for(lambda: any(ln.startswith("error: ") for ln in process_log(proc).splitlines()), 30)
        finally:
            stop_process(proc)


def test_zenoh_cli_put_publishes_a_frame_our_bus_decodes() -> None:
    port = free_port()
    key = keys.key("test", "robot.pose", robot_id="bot1")
    frame = RobotPose(
        header=Header(stamp=5.0, frame_id="map", source="cli", seq=3), robot_id="bot1", pose=EX["robot_pose"].pose
    )  # type: ignore[attr-defined]
    got: list[Frame] = []
    with zenoh_router(port) as bus:
        sub = bus.subscribe(key, lambda k, f: got.append(f), RobotPose)
        try:
            for _attempt in range(3):  # a put races the session's routing; retry a few times
                proc = spawn(_zenoh_cmd(port, "put", "--encoder", "sarw", "-k", key, "-v", to_json(frame)), "zenoh-put")
                try:
                    proc.wait(60)
                finally:
                    stop_process(proc)
                assert proc.returncode == 0, process_log(proc)
                if wait_for(lambda: bool(got), 5, drain=bus):
                    break
            assert got and got[0] == frame
        finally:
            sub.undeclare()


def test_zenoh_cli_put_with_a_typo_is_one_error_line() -> None:
    """The real zenoh CLI, a schema typo: one ``error:`` line, exit 1, no traceback."""
    key = keys.key("test", "game.events")
    bad = '{"header": {"schema": "game_evnt", "version": [1, 0]}, "kind": "note"}'
    cmd = [str(ZENOH), "--mode", "peer", "--cfg", "scouting/multicast/enabled:false", "--cfg", "listen/endpoints:[]"]
    proc = spawn([*cmd, "put", "--encoder", "sarw", "-k", key, "-v", bad], "zenoh-put-bad")
    try:
        proc.wait(60)
    finally:
        stop_process(proc)
    log = process_log(proc)
    lines = [ln for ln in log.splitlines() if ln.strip()]
    assert proc.returncode == 1, log
    assert lines == [f"error: {key}: field 'header.schema': expected a known schema, got 'game_evnt'"], log

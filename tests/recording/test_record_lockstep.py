"""Recordings of a lockstep study: what a file holds, that replays are
deterministic, that the study's figures come back from recordings, and how
damaged files and invalid frames are handled."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from collections import Counter
from pathlib import Path

import jsonschema
import pytest
from mcap.records import Chunk
from mcap.stream_reader import StreamReader

from sarw_edge.apps.study.replayed import figures_from_recordings
from sarw_edge.apps.study.study import run_game, seed_of
from sarw_edge.cli import main
from sarw_edge.errors import RecordingError
from sarw_edge.kinds import node_class
from sarw_edge.node.lockstep import Lockstep
from sarw_edge.protocol.codec import to_json
from sarw_edge.protocol.frames import Header as H
from sarw_edge.protocol.frames import HeadPose, NodePresence, Pose
from sarw_edge.protocol.sample import decode_sample
from sarw_edge.recording.reader import Recording
from sarw_edge.recording.recorder import Recorder
from sarw_edge.recording.replay import LockstepReplay, Player, ReplayOptions
from sarw_edge.recording.writer import McapSink, WriterOptions
from sarw_edge.viewer.schemas import SCHEMAS
from sarw_edge.workspace.files import load_scenario
from sarw_testkit.procs import REPO
from tests.recording.conftest import SCENARIO, Study


def _frames(path: Path) -> list[tuple[str, bytes]]:
    return [(m.topic, m.data) for m in Recording(path).messages(roles=("frame",))]


def test_the_study_records_each_trial_and_draws_its_figures_again_from_them(study: Study, tmp_path: Path) -> None:
    assert sorted(p.name for p in study.recordings.glob("*.mcap")) == ["human_000.mcap", "human_robot_000.mcap"]
    results, paths = figures_from_recordings(study.recordings, tmp_path)
    assert sorted(p.name for p in paths) == ["fig5b_costs.png", "fig6_map.png", "fig7_times.png"]
    assert all(p.stat().st_size > 10_000 for p in paths)
    for g in ("human", "human_robot"):
        assert results["groups"][g]["times_s"] == study.results["groups"][g]["times_s"]
    robot = next(t for t in study.trials if t["group"] == "human_robot")
    from sarw_edge.apps.study.replayed import trial_from_recording

    again = trial_from_recording(study.robot_trial)
    assert again.first_vpt == robot["first_vpt"]
    assert again.collected_by == robot["collected_by"]
    assert set(again.traces) == set(robot["traces"]) == {"human-h1", "base-r1"}


def test_recording_a_game_does_not_change_it(study: Study) -> None:
    sc = load_scenario(SCENARIO)
    tr = run_game(sc, SCENARIO, seed_of(0, "human_robot", 0), time_limit_s=240.0, alignment=True)
    assert [round(tr.time_s, 3)] == study.results["groups"]["human_robot"]["times_s"]


def test_frame_channels_hold_the_frames_own_bytes_with_their_json_schema(study: Study) -> None:
    rec = Recording(study.robot_trial)
    per_channel: Counter[tuple[str, str]] = Counter()
    answers: dict[str, int] = Counter()
    validators: dict[str, jsonschema.protocols.Validator] = {}
    for m in rec.messages():
        if m.role == "answer":
            answers[m.frame_schema] += 1
            continue
        if m.role != "frame":
            continue
        assert m.encoding == "msgpack"
        frame = decode_sample(m.topic, m.data)  # the bytes are the frame, as published
        assert m.schema == f"sarw.{frame.SCHEMA}"
        per_channel[(m.topic, m.schema)] += 1
        if per_channel[(m.topic, m.schema)] <= 2:  # check a couple per channel against the schema
            v = validators.get(m.schema)
            if v is None:
                sc = rec.schema_of(m.schema)
                assert sc is not None and sc.encoding == "jsonschema"
                v = validators[m.schema] = jsonschema.Draft202012Validator(json.loads(sc.data))
            v.validate(json.loads(to_json(frame)))
    streams = {t.split("/", 2)[2].split("/")[0] for t, _ in per_channel}
    assert {"human", "robot", "holograms", "game", "coord", "tf"} <= streams
    # the answers a node needs at start: every model, and the coordinator's snapshots
    assert answers["model_blob"] == 4 and answers["hologram_states"] >= 2
    assert rec.metadata["group"] == "human_robot" and rec.metadata["clock"] == "simulated"


def test_derived_channels_decode_as_the_foxglove_types(study: Study) -> None:
    rec = Recording(study.robot_trial)
    seen: dict[str, list[dict[str, object]]] = {}
    validators = {name: jsonschema.Draft202012Validator(s) for name, s in SCHEMAS.items()}
    for m in rec.messages(roles=("derived",)):
        assert m.encoding == "json" and m.schema in SCHEMAS
        msg = json.loads(m.data)
        got = seen.setdefault(m.topic, [])
        if len(got) < 3 or m.topic == "/scene/holograms":  # a few of each (big meshes validate slowly)
            validators[m.schema].validate(msg)
        got.append(msg)
    assert {"/scene/holograms", "/scene/room", "/scene/fov", "/scene/agents", "/scene/paths", "/log"} <= set(seen)
    assert {"/tf/holograms", "/tf/humans", "/tf/robots"} <= set(seen)
    # the holograms with their owners: a held one is labelled and coloured by its holder
    texts = {t["text"] for u in seen["/scene/holograms"] for e in u["entities"] for t in e["texts"]}  # type: ignore[index, union-attr, attr-defined]
    assert {"apple", "bottle", "cabbage", "tomato"} <= texts
    assert any(t.endswith("[r1]") for t in texts) and any(t.endswith("[h1]") for t in texts)
    last = seen["/scene/holograms"][-1]
    tris = [tr for e in last["entities"] for tr in e["triangles"]]  # type: ignore[attr-defined, union-attr]
    assert len(tris) == 4 and all(len(t["indices"]) > 30 for t in tris)
    children = {t["child_frame_id"] for t in seen["/tf/holograms"][-1]["transforms"]}  # type: ignore[index, union-attr]
    assert children == {"hologram/apple", "hologram/bottle", "hologram/cabbage", "hologram/tomato"}
    assert any("collected" in str(m["message"]) for m in seen["/log"])


def _replay_vpt(study: Study) -> tuple[list[tuple[str, bytes]], Player]:
    """A fresh VPT worker (same id and incarnation) fed the recording, its
    own outputs left out of the replay."""
    rec = Recording(study.robot_trial)
    inc = next(
        decode_sample(m.topic, m.data).incarnation  # type: ignore[attr-defined]
        for m in rec.messages(roles=("frame",))
        if m.topic.endswith("/presence/sim/vpt")
    )
    from sarw_edge.apps.study.layout import STUDY_RATES, game_nodes

    spec = next(s for s in game_nodes(load_scenario(SCENARIO), SCENARIO, STUDY_RATES, False) if s.kind == "vpt-worker")
    ls = Lockstep(workspace="study", seed=1, health=False)
    player = Player([study.robot_trial], ReplayOptions(exclude=("sarw/study/human/*/vpt/**", "sarw/study/health/**")))
    replay = LockstepReplay(ls, player)
    got: list[tuple[str, bytes]] = []
    probe = ls.network.endpoint("study", "probe")
    probe.subscribe_raw("sarw/study/human/*/vpt/**", lambda k, d, _e: got.append((k, d)))
    ls.add(node_class("vpt-worker"), "vpt", spec.params, incarnation=inc)
    ls.run_until(replay.end_s)
    ls.close()
    return got, player


def test_a_vpt_worker_fed_a_replay_gives_the_recorded_vpt_frames(study: Study) -> None:
    recorded = [(k, d) for k, d in _frames(study.robot_trial) if "/vpt/" in k]
    first, player = _replay_vpt(study)
    assert player.stats.skipped == {} and player.stats.answered >= 5  # snapshot + models
    assert len(recorded) > 20
    assert first == recorded  # byte for byte: same input, same output
    second, _ = _replay_vpt(study)
    assert second == first


def _chunk_offsets(path: Path) -> list[tuple[int, int]]:
    """(offset, end) of every chunk record."""
    out = []
    with path.open("rb") as f:
        reader = StreamReader(f, emit_chunks=True)
        pos = 8
        for rec in reader.records:
            if isinstance(rec, Chunk):
                out.append((pos, f.tell()))
            pos = f.tell()
    return out


def test_a_truncated_file_reads_to_its_last_chunk_and_says_where_it_stops(
    study: Study, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    full = _frames(study.robot_trial)
    data = study.robot_trial.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 6 // 10])
    rec = Recording(cut)
    got = [(m.topic, m.data) for m in rec.messages(roles=("frame",))]
    assert 0 < len(got) < len(full) and got == full[: len(got)]
    (damage,) = rec.damage
    chunks = _chunk_offsets(study.robot_trial)
    assert damage.offset in {o for o, _ in chunks} | {e for _, e in chunks}  # a record boundary
    assert damage.offset < len(data) * 6 // 10
    assert main(["record", "info", str(cut)]) == 1
    out = capsys.readouterr()
    assert "not closed cleanly" in out.out and f"offset {damage.offset}" in out.err
    # a replay plays what is readable and says the rest was not
    player = Player([cut])
    sent = [i.key for i in player.items() if not i.excluded]
    assert len(sent) == len([k for k, _ in got if "/presence/" not in k])
    assert player.stats.damage and player.stats.damage[0][1].offset == damage.offset


def test_a_corrupted_chunk_is_skipped_by_offset_and_the_rest_is_read(study: Study, tmp_path: Path) -> None:
    full = _frames(study.robot_trial)
    data = bytearray(study.robot_trial.read_bytes())
    chunks = _chunk_offsets(study.robot_trial)
    start, end = chunks[len(chunks) // 2]
    mid = (start + end) // 2
    data[mid : mid + 16] = bytes(16)  # inside the chunk's compressed data
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    rec = Recording(bad)
    got = [(m.topic, m.data) for m in rec.messages(roles=("frame",))]
    assert [d.offset for d in rec.damage] == [start]
    assert "chunk skipped" in rec.damage[0].what
    assert 0 < len(full) - len(got) < len(full) // 4  # only that chunk's frames are gone
    assert got[-1] == full[-1]  # the file's summary: later chunks resolve their channels


def test_a_file_that_is_not_mcap_is_refused_at_offset_0(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = tmp_path / "x.mcap"
    p.write_bytes(b"PK\x03\x04 not a recording")
    with pytest.raises(RecordingError) as e:
        Recording(p)
    assert e.value.offset == 0
    assert main(["record", "info", str(p)]) == 1
    assert "error:" in capsys.readouterr().err and "offset 0" in str(e.value)


def test_invalid_frames_on_replay_are_counted_and_skipped(tmp_path: Path) -> None:
    path = tmp_path / "mixed.mcap"
    sink = McapSink(path, WriterOptions(compression="lz4"))
    rec = Recorder(sink)
    good = HeadPose(H(1.0, "map", "d/n", 1), "h1", Pose())
    from sarw_edge.protocol.codec import encode

    rec.frame("sarw/t/human/h1/head", encode(good), 1_000_000_000)
    rec.frame("sarw/t/human/h1/head", b"\xc1 not msgpack", 1_100_000_000)
    rec.frame("sarw/t/human/h2/head", encode(good), 1_200_000_000)  # the key says h2, the frame h1
    rec.frame("sarw/t/presence/d/n", encode(NodePresence(H(), "d", "n", "echo", "i")), 1_300_000_000)
    rec.frame("sarw/t/human/h1/head", encode(good), 1_400_000_000)
    rec.close()
    assert rec.rejected == {"record:no_header": 1, "key_id": 1}  # recorded all the same
    player = Player([path])
    sent = [i for i in player.items() if not i.excluded]
    assert [i.key for i in sent] == ["sarw/t/human/h1/head", "sarw/t/human/h1/head"]  # presence left out
    assert player.stats.skipped == {"msgpack": 1, "key_id": 1}
    assert [round(i.log_s, 3) for i in sent] == [1.0, 1.4]
    # a key subset, and looping: the same frames again
    only = Player([path], ReplayOptions(keys=("sarw/t/presence/**",), presence=True, loop=True))
    it = only.items()
    again = [next(it).key for _ in range(3)]
    assert again == ["sarw/t/presence/d/n"] * 3 and only.stats.loops == 2


@pytest.mark.parametrize("compression", ["zstd", "none"])
def test_split_files_each_stand_alone(study: Study, tmp_path: Path, compression: str) -> None:
    """Re-recording a recording's frames with a small split size: every file
    has the models, the snapshot and the scene; together they hold every frame."""
    src = Recording(study.robot_trial)
    sink = McapSink(tmp_path / "split.mcap", WriterOptions(compression=compression, split_bytes=150_000))
    rec = Recorder(sink)
    from sarw_edge.protocol.frames import Frame

    for m in src.messages(roles=("frame", "answer")):
        if m.role == "frame":
            rec.frame(m.topic, m.data, m.log_ns)
        else:
            f: Frame = decode_sample(m.topic, m.data)
            rec.answer(m.topic, f, m.log_ns)
    rec.close()
    paths = sink.paths
    assert len(paths) >= 3 and all(st.closed_cleanly for st in sink.stats.files)
    together: list[tuple[str, bytes]] = []
    for p in paths:
        r = Recording(p)
        msgs = list(r.messages())
        assert r.damage == [] and r.clean
        roles = Counter(m.role for m in msgs)
        assert roles["answer"] >= 5  # every model and the latest snapshot, again
        assert any(m.topic == "/scene/holograms" for m in msgs)
        together += [(m.topic, m.data) for m in msgs if m.role == "frame"]
    assert together == _frames(study.robot_trial)


def test_a_full_disk_stops_the_recording_with_a_message_and_a_readable_file(study: Study, tmp_path: Path) -> None:
    """A file-size limit (RLIMIT_FSIZE) in a child process: the record node,
    fed a replay under the lockstep driver, stops when the kernel refuses."""
    out = tmp_path / "full.mcap"
    script = textwrap.dedent(
        f"""
        import resource, signal
        resource.setrlimit(resource.RLIMIT_FSIZE, (300_000, 300_000))
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        from sarw_edge.kinds import node_class
        from sarw_edge.node.lockstep import Lockstep
        from sarw_edge.recording.replay import LockstepReplay, Player
        ls = Lockstep(workspace="study", health=False)
        replay = LockstepReplay(ls, Player([{str(study.robot_trial)!r}]))
        node = ls.add(node_class("record"), "rec", {{"output": {str(out)!r}, "flush_s": 0.5}})
        ls.run_until(replay.end_s)
        ls.close()
        print("FAILED:", node.failed)
        print("FRAMES:", node.recorder.sink.stats.frames)
        """
    )
    proc = subprocess.run([sys.executable, "-c", script], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "refused more bytes" in proc.stdout and "EFBIG" in proc.stdout, proc.stdout
    assert out.stat().st_size <= 300_000
    rec = Recording(out)
    frames = list(rec.messages(roles=("frame",)))
    assert len(frames) > 100
    assert [d.what for d in rec.damage] == [
        "the file ends after its last complete record, without a summary (not closed cleanly)"
    ]

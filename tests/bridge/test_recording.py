"""mp-record / mp-replay: a real Maze_1 run recorded to MCAP and replayed onto a fresh hub."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import threading
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import msgspec
import pytest
import zenoh
from mcap.reader import make_reader

from bridge import messages as m
from bridge.keys import Keys
from bridge.recording import (
    ENCODING_KEY, MAZE_METADATA, VIEW_KEY, McapRecorder, RecordedMaze, json_schema, read_maze, read_recording, record_main,
    replay_main,
)
from bridge.session import free_loopback_endpoint
from actors.foxglove.scene import maze_update
from tests.conftest import MAZE_1, ROOT, wait_for
from tests.foxglove.protobuf import stamp_seconds
from world.geometry import build_world
from world.maze_file import load_maze

RUN_TYPES = {"Frame", "WheelCommand", "TruthBatch", "Decision", "TreeSnapshot", "RunResult", "Start", "LogRecord", "Heartbeat"}
"""What a launch run publishes."""


def tool(name: str, *args: str) -> list[str]:
    """The command line of mp-record / mp-replay (whether or not the console scripts are installed)."""
    return [sys.executable, "-c", f"import sys; from bridge.recording import {name}; sys.exit({name}())", *args]


@dataclass(frozen=True)
class Recording:
    path: Path
    keys: Keys
    run: dict


@pytest.fixture(scope="module")
def maze_1_recording(tmp_path_factory: pytest.TempPathFactory) -> Recording:
    """mp-record on the hub of a real launch run of Maze_1 with the kinematic body, listening
    before the launch starts: so the launch is --insecure (a default one has no credentials to
    give before it starts)."""
    tmp = tmp_path_factory.mktemp("recording")
    keys = Keys(robot=f"t{os.getpid()}_recording")
    endpoint = free_loopback_endpoint()
    path = tmp / "maze_1.mcap"
    recorder = subprocess.Popen(tool("record_main", "--out", str(path), "--maze", str(MAZE_1), "--connect", endpoint, keys.all),
                                cwd=ROOT, stderr=subprocess.PIPE, text=True)
    try:
        assert "recording" in recorder.stderr.readline()
        run = subprocess.run([sys.executable, "launch.py", "--body", "kinematic", "--maze", str(MAZE_1), "--listen", endpoint,
                              "--robot", keys.robot, "--out", str(tmp / "run"), "--insecure"], cwd=ROOT, capture_output=True, text=True, timeout=60)
        assert run.returncode == 0, run.stderr
    finally:
        recorder.send_signal(2)  # Ctrl-C: the recorder finishes the file
        _, err = recorder.communicate(timeout=10)
    assert recorder.returncode == 0, err
    assert f"written to {path}" in err
    return Recording(path=path, keys=keys, run=json.loads((tmp / "run" / "run.json").read_text()))


def test_the_recording_holds_every_message_type_of_the_run_with_its_json_schema(maze_1_recording: Recording) -> None:
    with open(maze_1_recording.path, "rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        samples = {c.id: c for c in summary.channels.values() if VIEW_KEY not in c.metadata}
        schemas = {summary.schemas[c.schema_id].name: summary.schemas[c.schema_id] for c in samples.values()}
        assert set(schemas) >= RUN_TYPES
        for name, schema in schemas.items():
            assert schema.encoding == "jsonschema" and json.loads(schema.data) == json.loads(json.dumps(json_schema(m.BY_NAME[name])))
        for channel in samples.values():
            assert channel.topic.startswith(maze_1_recording.keys.root + "/") and channel.message_encoding == "json"
            assert channel.metadata[ENCODING_KEY] == f"application/json;{summary.schemas[channel.schema_id].name}"
        counts: Counter[str] = Counter()
        for schema, channel, message in reader.iter_messages():
            if channel.id in samples:
                m.decode(message.data, m.BY_NAME[schema.name])  # every payload is a valid message of its schema
                counts[schema.name] += 1
    assert sum(summary.statistics.channel_message_counts[c] for c in samples) == sum(counts.values())
    recorded = list(read_recording(maze_1_recording.path))
    decisions = [m.decode(s.payload, m.Decision) for s in recorded if s.encoding.endswith(";Decision")]
    results = [m.decode(s.payload, m.RunResult) for s in recorded if s.encoding.endswith(";RunResult")]
    starts = [m.decode(s.payload, m.Start) for s in recorded if s.encoding.endswith(";Start")]
    truths = [t for s in recorded if s.encoding.endswith(";TruthBatch") for t in m.decode(s.payload, m.TruthBatch).truths]
    assert len(results) == 1 and results[0].solved and results[0].number_of_nodes == maze_1_recording.run["number_of_nodes"]
    # Nothing was lost: the decisions are the changes of the same run in process (the lockstep
    # run is the same run, bit for bit), and the body's truths cover every frame once, in order.
    assert decisions == decision_changes(starts[0].config) and len(decisions) > 100
    assert [t.seq for t in truths] == list(range(len(truths))) and len(truths) > results[0].cycles


def test_the_recording_has_the_foxglove_scene_logs_and_the_maze(maze_1_recording: Recording) -> None:
    with open(maze_1_recording.path, "rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        view = {c.id: c for c in summary.channels.values() if VIEW_KEY in c.metadata}
        assert {c.topic: summary.schemas[c.schema_id].name for c in view.values()} == {
            "/maze": "foxglove.SceneUpdate", "/robot": "foxglove.SceneUpdate", "/trail": "foxglove.SceneUpdate",
            "/pose": "foxglove.FrameTransform", "/log": "foxglove.Log",
        }
        for channel in view.values():
            schema = summary.schemas[channel.schema_id]
            assert channel.message_encoding == "protobuf" and schema.encoding == "protobuf" and schema.data
            assert summary.statistics.channel_message_counts[channel.id] > 0, channel.topic
        payloads: dict[str, list[bytes]] = {}
        for _, channel, message in reader.iter_messages():
            if channel.id in view:
                payloads.setdefault(channel.topic, []).append(message.data)
        metadata = {r.name: r.metadata for r in reader.iter_metadata()}
    world = build_world(load_maze(MAZE_1))
    assert payloads["/maze"][0] == maze_update(world).encode()
    assert any(b"controller" in log for log in payloads["/log"]) and any(b"agent" in log for log in payloads["/log"])
    run_s = maze_1_recording.run["sim_time_s"]
    for topic in ("/log", "/pose"):  # robot time (seconds from the run's start), not wall time
        assert all(stamp_seconds(p) <= run_s + 1 for p in payloads[topic]), topic
    assert stamp_seconds(payloads["/pose"][-1]) >= run_s - 1
    assert metadata[MAZE_METADATA]["sha256"] == hashlib.sha256(MAZE_1.read_bytes()).hexdigest()
    maze = read_maze(maze_1_recording.path)
    assert maze is not None and maze.name == "maze_1.txt" and maze.text == MAZE_1.read_text()
    assert maze.world().wall_boxes.tolist() == world.wall_boxes.tolist()
    assert all(s.key.startswith(maze_1_recording.keys.root + "/") for s in read_recording(maze_1_recording.path))


def test_the_viewer_takes_the_maze_from_a_recording(maze_1_recording: Recording, hub: zenoh.Session, keys: Keys,
                                                    spawn: Callable[..., subprocess.Popen[str]]) -> None:
    from tests.foxglove.test_foxglove_actor import WsClient, actor_url

    proc = spawn("actors.foxglove", "--maze", str(maze_1_recording.path), "--port", "0")
    assert wait_for(lambda: actor_url(hub, keys) is not None or proc.poll() is not None, timeout_s=15)
    url = actor_url(hub, keys)
    assert url is not None, proc.stderr.read() if proc.stderr else ""
    client = WsClient(int(url.rsplit(":", 1)[1]))
    try:
        channels = {c["topic"]: c["id"] for c in client.recv_json("advertise")["channels"]}
        client.send_json({"op": "subscribe", "subscriptions": [{"id": 1, "channelId": channels["/maze"]}]})
        assert client.recv_message(1) == maze_update(build_world(load_maze(MAZE_1))).encode()
    finally:
        client.close()


def test_without_maze_the_recorder_takes_the_maze_of_the_launch_it_attaches_to(tmp_path: Path) -> None:
    from bridge.launches import live_launches

    robot = f"t{os.getpid()}_attached"
    launch = subprocess.Popen([sys.executable, "launch.py", "--body", "kinematic", "--realtime", "--maze", str(MAZE_1),
                               "--robot", robot, "--listen", free_loopback_endpoint(), "--out", str(tmp_path / "run")],
                              cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        assert wait_for(lambda: any(e.robot == robot for e in live_launches()), timeout_s=30)
        out = tmp_path / "attached.mcap"
        done = subprocess.run(tool("record_main", "--out", str(out), "--duration", "3"), cwd=ROOT,
                              capture_output=True, text=True, timeout=60)
    finally:
        launch.send_signal(2)
        launch.wait(timeout=20)
    assert done.returncode == 0, done.stderr
    assert f"with the maze {MAZE_1}" in done.stderr
    maze = read_maze(out)
    assert maze is not None and maze.text == MAZE_1.read_text()


def test_a_bad_maze_for_the_recording_is_refused_before_recording(tmp_path: Path) -> None:
    bad = tmp_path / "bad.txt"
    bad.write_text("not a maze\n")
    out = tmp_path / "x.mcap"
    done = subprocess.run(tool("record_main", "--out", str(out), "--maze", str(bad), "--connect", free_loopback_endpoint()),
                          cwd=ROOT, capture_output=True, text=True, timeout=30)
    assert done.returncode == 2 and not out.exists()
    assert len(done.stderr.strip().splitlines()) == 1 and "bad.txt" in done.stderr and "Traceback" not in done.stderr


def decision_changes(config: m.ControllerConfig) -> list[m.Decision]:
    """Every Decision of a kinematic Maze_1 run in process that differs from the one before it
    in more than its seq and time: what the controller actor publishes."""
    from actors.body.lockstep import run_lockstep
    from actors.body.registry import get_body
    from actors.controller.core import Controller
    from world.geometry import build_world
    from world.maze_file import load_maze

    body = get_body("kinematic").make(world=build_world(load_maze(MAZE_1)), noise_sigma_m=0.0, seed=0, gui=False)
    events: list[m.Message] = []
    run_lockstep(body, Controller(config=config), on_events=events.extend)
    changes: list[m.Decision] = []
    for event in events:
        if isinstance(event, m.Decision) and (
                not changes or msgspec.structs.replace(event, seq=0, t_s=0.0, cycle=0)
                != msgspec.structs.replace(changes[-1], seq=0, t_s=0.0, cycle=0)):
            changes.append(event)
    return changes


def test_a_fast_replay_onto_a_fresh_hub_reproduces_the_decision_sequence(
    maze_1_recording: Recording, hub: zenoh.Session, hub_endpoint: str,
) -> None:
    recorded = list(read_recording(maze_1_recording.path))
    got: list[tuple[str, str, bytes]] = []
    lock = threading.Lock()

    def on_sample(sample: zenoh.Sample) -> None:
        with lock:
            got.append((str(sample.key_expr), str(sample.encoding), sample.payload.to_bytes()))

    sub = hub.declare_subscriber(maze_1_recording.keys.all, on_sample)
    started = time.monotonic()
    done = subprocess.run(tool("replay_main", str(maze_1_recording.path), "--as-fast-as-possible", "--connect", hub_endpoint),
                          cwd=ROOT, capture_output=True, text=True, timeout=30)
    assert done.returncode == 0, done.stderr
    missing = lambda: Counter((s.key.rsplit("/", 2)[-2:][-1], s.encoding) for s in recorded) - Counter(  # noqa: E731
        (k.rsplit("/", 2)[-1], e) for k, e, _ in got)
    assert wait_for(lambda: len(got) >= len(recorded), timeout_s=5), f"{len(got)} of {len(recorded)}: missing {missing()}"
    elapsed = time.monotonic() - started
    sub.undeclare()
    recorded_span_s = (recorded[-1].log_time_ns - recorded[0].log_time_ns) / 1e9
    assert elapsed < recorded_span_s  # faster than the run itself, startup included

    def decisions(samples: list[tuple[str, str, bytes]]) -> list[m.Decision]:
        return [m.decode(p, m.Decision) for _, e, p in samples if e == m.encoding_of(m.Decision)]

    replayed = decisions(got)
    assert len(replayed) > 100 and replayed == decisions([(s.key, s.encoding, s.payload) for s in recorded])  # seq, chosen, node...
    assert Counter((k, e) for k, e, _ in got) == Counter((s.key, s.encoding) for s in recorded)
    assert f"{len(recorded)} messages" in done.stderr


def write_recording(path: Path, samples: list[tuple[str, m.Message, int]]) -> None:
    with open(path, "wb") as stream:
        recorder = McapRecorder(stream=stream)
        for key, msg, t_ns in samples:
            recorder.add(key=key, encoding=m.encoding_of(type(msg)), payload=m.encode(msg), log_time_ns=t_ns)
        recorder.finish()


def test_replay_keeps_the_recorded_pace_scaled_by_the_speed(tmp_path: Path, hub: zenoh.Session, hub_endpoint: str, keys: Keys) -> None:
    path = tmp_path / "paced.mcap"
    beats = [m.Heartbeat(actor="body", seq=k, period_s=0.6) for k in range(3)]
    write_recording(path, [(keys.heartbeat("body"), beat, 10**18 + k * 600_000_000) for k, beat in enumerate(beats)])
    arrivals: list[tuple[float, m.Message]] = []
    sub = hub.declare_subscriber(keys.heartbeats, lambda s: arrivals.append((time.monotonic(), m.decode_any(s.payload.to_bytes(), str(s.encoding)))))
    done = subprocess.run(tool("replay_main", str(path), "--speed", "2", "--connect", hub_endpoint),
                          cwd=ROOT, capture_output=True, text=True, timeout=30)
    assert done.returncode == 0, done.stderr
    assert wait_for(lambda: len(arrivals) == 3, timeout_s=2)
    sub.undeclare()
    assert [msg for _, msg in arrivals] == beats
    gaps = [b - a for (a, _), (b, _) in zip(arrivals, arrivals[1:])]
    assert all(0.25 <= gap <= 0.45 for gap in gaps), gaps  # 0.6 s recorded at speed 2


def test_the_recorder_keeps_order_schemas_and_encodings_of_any_sample(tmp_path: Path) -> None:
    path = tmp_path / "mixed.mcap"
    start = m.Start(config=m.ControllerConfig(), run_id="r1")
    with open(path, "wb") as stream:
        recorder = McapRecorder(stream=stream)
        recorder.add(key="mp/r/agent/control", encoding=m.encoding_of(m.Start), payload=m.encode(start), log_time_ns=5)
        recorder.add(key="mp/r/other", encoding="zenoh/bytes", payload=b"\x00\x01", log_time_ns=5)  # same time
        recorder.add(key="mp/r/agent/control", encoding=m.encoding_of(m.Abort), payload=m.encode(m.Abort(reason="x")), log_time_ns=4)
        recorder.finish()
    samples = list(read_recording(path))
    assert [(s.key, s.encoding) for s in samples] == [
        ("mp/r/agent/control", "application/json;Start"), ("mp/r/other", "zenoh/bytes"), ("mp/r/agent/control", "application/json;Abort")]
    assert [s.log_time_ns for s in samples] == [5, 6, 7]  # strictly increasing: arrival order survives replay
    assert m.decode(samples[0].payload) == start and samples[1].payload == b"\x00\x01"
    with open(path, "rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None
    by_topic = {(c.topic, c.metadata[ENCODING_KEY]): c for c in summary.channels.values()}
    assert by_topic[("mp/r/other", "zenoh/bytes")].schema_id == 0  # not ours: no schema
    assert summary.schemas[by_topic[("mp/r/agent/control", "application/json;Start")].schema_id].name == "Start"


@pytest.mark.parametrize("msg_type", m.ALL_MESSAGES, ids=lambda t: t.__name__)
def test_each_schema_is_a_top_level_object_naming_every_field(msg_type: type[m.Message]) -> None:
    schema = json_schema(msg_type)
    assert schema["type"] == "object" and schema["title"] == msg_type.__name__
    assert set(schema["properties"]) == {*msg_type.__struct_fields__, "type"}
    for ref in json.dumps(schema).split('"$ref": "#/$defs/')[1:]:
        assert ref.split('"', 1)[0] in schema["$defs"]


def test_bad_files_are_one_line_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert replay_main([str(tmp_path / "missing.mcap")]) == 2
    assert capsys.readouterr().err == f"mp-replay: cannot read {tmp_path / 'missing.mcap'}: No such file or directory\n"
    junk = tmp_path / "junk.mcap"
    junk.write_text("not mcap at all")
    assert replay_main([str(junk)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"mp-replay: {junk}: not a readable MCAP recording") and err.count("\n") == 1
    assert record_main(["--out", str(tmp_path / "no" / "such" / "dir.mcap")]) == 2
    assert capsys.readouterr().err == f"mp-record: cannot write {tmp_path / 'no/such/dir.mcap'}: No such file or directory\n"

"""The official Foxglove protocol client (``@foxglove/ws-protocol`` under node) against two real
``launch.py --foxglove`` runs at once: both subprotocols, free ports, every channel streaming."""

from __future__ import annotations

import base64
import json
import os
import queue
import re
import signal
import subprocess
import sys
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from bridge import messages as m
from bridge.session import free_loopback_endpoint
from tests.conftest import MAZE_1, ROOT

NODE_DIR = ROOT / "tests" / "foxglove" / "node"
URL_LINE = re.compile(r"^foxglove: live view of (\S+) on (ws://127\.0\.0\.1:(\d+))")
TOPICS = ("/maze", "/robot", "/trail", "/pose", "/log", "/frame", "/wheels", "/decision", "/tree")
SCHEMAS = {
    "/maze": "foxglove.SceneUpdate", "/robot": "foxglove.SceneUpdate", "/trail": "foxglove.SceneUpdate",
    "/pose": "foxglove.FrameTransform", "/log": "foxglove.Log",
    "/frame": "Frame", "/wheels": "WheelCommand", "/decision": "Decision", "/tree": "TreeSnapshot",
}
ROBOT_TIME_LIMIT_NS = 10**12
"""A robot-time stamp of a short run is far below this; a wall-clock one (since 1970) far above."""


@dataclass
class LiveRun:
    proc: subprocess.Popen[str]
    url: str
    port: int
    root: str


def _start(tmp: Path, robot: str) -> tuple[subprocess.Popen[str], queue.Queue[str]]:
    """A real-time launch (it lasts long enough for a client to join) whose stderr lines are queued."""
    proc = subprocess.Popen(
        [sys.executable, "launch.py", "--foxglove", "--body", "kinematic", "--realtime", "--maze", str(MAZE_1),
         "--robot", robot, "--listen", free_loopback_endpoint(), "--out", str(tmp / robot)],
        cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )
    lines: queue.Queue[str] = queue.Queue()
    assert proc.stderr is not None
    stderr = proc.stderr
    threading.Thread(target=lambda: [lines.put(line) for line in stderr], daemon=True).start()
    return proc, lines


def _url(proc: subprocess.Popen[str], lines: queue.Queue[str]) -> re.Match[str]:
    seen: list[str] = []
    while True:
        try:
            line = lines.get(timeout=90)
        except queue.Empty:
            raise AssertionError(f"no Foxglove URL printed; stderr: {''.join(seen)}") from None
        seen.append(line)
        if found := URL_LINE.match(line):
            return found


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[LiveRun, LiveRun]]:
    assert (NODE_DIR / "node_modules" / "@foxglove" / "ws-protocol").is_dir(), f"run `npm ci` in {NODE_DIR}"
    tmp = tmp_path_factory.mktemp("foxglove")
    started = [_start(tmp, f"t{os.getpid()}_fox{i}") for i in (1, 2)]
    try:
        runs = []
        for proc, lines in started:
            found = _url(proc, lines)
            runs.append(LiveRun(proc=proc, url=found[2], port=int(found[3]), root=found[1]))
        yield runs[0], runs[1]
    finally:
        for proc, _ in started:
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        for proc, _ in started:
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()


def ws_protocol_client(url: str, subprotocol: str) -> dict:
    """Run the node client until every topic had a message; its report."""
    done = subprocess.run(["node", "client.mjs", url, subprotocol, "60", *TOPICS], cwd=NODE_DIR,
                          capture_output=True, text=True, timeout=90)
    report = json.loads(done.stdout)
    assert done.returncode == 0, (report, done.stderr)
    return report


def test_a_plain_install_has_what_the_live_view_and_the_recordings_need() -> None:
    from importlib.metadata import requires

    plain = [req for req in requires("metalphoenix") or [] if "extra ==" not in req]
    assert any(req.startswith("foxglove-sdk") for req in plain) and any(req.startswith("mcap") for req in plain)


def test_two_launches_serve_foxglove_on_two_ports(two_runs: tuple[LiveRun, LiveRun]) -> None:
    first, second = two_runs
    assert first.port != second.port
    assert first.proc.poll() is None and second.proc.poll() is None


@pytest.mark.parametrize("subprotocol", ["foxglove.websocket.v1", "foxglove.sdk.v1"])
def test_the_official_client_sees_every_channel_with_its_schema_and_messages_on_each(
    two_runs: tuple[LiveRun, LiveRun], subprotocol: str,
) -> None:
    run = two_runs[0] if subprotocol == "foxglove.websocket.v1" else two_runs[1]
    report = ws_protocol_client(run.url, subprotocol)
    assert report["subprotocol"] == subprotocol and report["server"] == f"MetalPhoenix {run.root}"
    assert report["errors"] == []
    channels = report["channels"]
    assert {topic: channels[topic]["schemaName"] for topic in TOPICS} == SCHEMAS
    for topic in TOPICS:
        assert channels[topic]["encoding"] == ("json" if topic in ("/frame", "/wheels", "/decision", "/tree") else "protobuf")
        assert channels[topic]["schemaLength"] > 0
    messages = report["messages"]
    assert set(messages) >= set(TOPICS)
    for topic in TOPICS:  # robot time, not wall time
        assert 0 <= int(messages[topic]["timestamp"]) < ROBOT_TIME_LIMIT_NS, topic
    frame = m.decode(base64.b64decode(messages["/frame"]["data"]), m.Frame)
    assert abs(int(messages["/frame"]["timestamp"]) - frame.t_s * 1e9) < 1e9
    log = base64.b64decode(messages["/log"]["data"])
    assert any(name in log for name in (b"agent", b"controller", b"body", b"logger", b"foxglove"))

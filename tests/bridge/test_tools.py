"""The inspection tools against a real Zenoh network: mp-echo, mp-hz, mp-topics, mp-actors."""

from __future__ import annotations

import contextlib
import json
import re
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh

from bridge import messages as m
from bridge.keys import Keys
from bridge.session import free_loopback_endpoint
from tests.conftest import ROOT, alive_tokens, wait_for

BIN = Path(sys.executable).parent

FRAME = m.Frame(seq=5, t_s=0.25, front_m=None, left_m=0.195, right_m=0.195, yaw_deg=90.0)


def _publish_until(hub: zenoh.Session, key: str, stop: threading.Event) -> None:
    """Frames on key every 20 ms until stop."""
    encoding = zenoh.Encoding(m.encoding_of(m.Frame))
    while not stop.is_set():
        hub.put(key, m.encode(FRAME), encoding=encoding)
        time.sleep(0.02)


@contextlib.contextmanager
def _publishing(hub: zenoh.Session, key: str) -> Iterator[None]:
    stop = threading.Event()
    pub = threading.Thread(target=_publish_until, args=(hub, key, stop))
    pub.start()
    try:
        yield
    finally:
        stop.set()
        pub.join()


def _tool(script: str, *args: str, timeout_s: float = 20) -> subprocess.CompletedProcess[str]:
    code = f"import sys; from bridge.tools import {script}; sys.exit({script}(sys.argv[1:]))"
    return subprocess.run([sys.executable, "-c", code, *args], cwd=ROOT, capture_output=True, text=True, timeout=timeout_s)


def test_mp_echo_prints_decoded_messages_with_key_and_time(hub, hub_endpoint: str, keys: Keys) -> None:
    with _publishing(hub, keys.topic("frame")):
        done = _tool("echo_main", f"{keys.root}/**", "--count", "3", "--connect", hub_endpoint)
    lines = done.stdout.strip().splitlines()
    assert done.returncode == 0 and len(lines) == 3
    clock, robot_time, key, payload = lines[0].split(" ", 3)
    assert key == keys.topic("frame") and len(clock) == 12 and robot_time == f"t={FRAME.t_s:.3f}"
    assert m.decode(payload.encode(), m.Frame) == FRAME


def test_mp_echo_takes_a_relative_key_under_robot_and_a_field(hub, hub_endpoint: str, keys: Keys) -> None:
    with _publishing(hub, keys.topic("frame")):
        done = _tool("echo_main", "body/frame", "--robot", keys.robot, "--field", "left_m", "--count", "2",
                     "--connect", hub_endpoint)
        named = _tool("echo_main", "frame", "--robot", keys.robot, "--count", "1", "--connect", hub_endpoint)
    assert done.returncode == 0, done.stderr
    assert [line.split(" ", 2)[2] for line in done.stdout.splitlines()] == [f"{keys.topic('frame')} 0.195"] * 2
    assert named.returncode == 0 and named.stdout.split(" ")[2] == keys.topic("frame")


def test_mp_echo_refuses_a_field_the_topic_has_not(hub_endpoint: str, keys: Keys) -> None:
    done = _tool("echo_main", "frame", "--robot", keys.robot, "--field", "speed", "--connect", hub_endpoint)
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and "Traceback" not in done.stderr
    assert "--field speed: no such field in Frame" in done.stderr and "left_m" in done.stderr


def test_mp_echo_pretty_lays_one_field_a_line(hub, hub_endpoint: str, keys: Keys) -> None:
    with _publishing(hub, keys.topic("frame")):
        done = _tool("echo_main", "frame", "--robot", keys.robot, "--pretty", "--count", "1", "--connect", hub_endpoint)
    lines = done.stdout.splitlines()
    assert done.returncode == 0 and lines[0].startswith("--- ") and lines[0].endswith(f"{keys.topic('frame')} Frame")
    assert "front_m: null" in lines and "left_m: 0.195" in lines and "yaw_deg: 90.0" in lines


def test_mp_echo_into_head_ends_quietly(hub, hub_endpoint: str, keys: Keys) -> None:
    with _publishing(hub, keys.topic("frame")):
        done = subprocess.run(f"set -o pipefail; {BIN / 'mp-echo'} --robot {keys.robot} --connect {hub_endpoint} | head -1",
                              shell=True, executable="/bin/bash", capture_output=True, text=True, timeout=20)
    assert done.returncode == 0, done.stderr
    assert len(done.stdout.splitlines()) == 1 and not done.stderr.strip(), done.stderr


def test_mp_hz_into_head_ends_quietly(hub, hub_endpoint: str, keys: Keys) -> None:
    with _publishing(hub, keys.topic("frame")):
        done = subprocess.run(f"set -o pipefail; {BIN / 'mp-hz'} --robot {keys.robot} --connect {hub_endpoint} | head -1",
                              shell=True, executable="/bin/bash", capture_output=True, text=True, timeout=20)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith(keys.topic("frame")) and not done.stderr.strip(), done.stderr


@pytest.mark.parametrize("tool", ("mp-echo", "mp-hz", "mp-actors", "mp-topics"))
def test_a_tool_says_in_one_line_that_no_hub_answers(tool: str) -> None:
    started = time.monotonic()
    done = subprocess.run([str(BIN / tool), "--connect", free_loopback_endpoint()], capture_output=True, text=True,
                          timeout=20)
    assert time.monotonic() - started <= 5.0
    assert done.returncode == 1 and "Traceback" not in done.stderr
    assert done.stderr.strip().splitlines() == [done.stderr.strip()] and "no Zenoh hub answers" in done.stderr


def test_mp_hz_reports_rate_period_statistics_and_bandwidth(hub, hub_endpoint: str, keys: Keys) -> None:
    with _publishing(hub, keys.topic("frame")):
        done = _tool("hz_main", "frame", "--robot", keys.robot, "--duration", "3", "--connect", hub_endpoint)
    line = [line for line in done.stdout.splitlines() if line.startswith(keys.topic("frame"))][-1]
    numbers = dict(re.findall(r"(mean|min|max|std) ([\d.]+) ms", line))
    rate = float(line.split(": ")[1].split()[0])
    assert 20 <= rate <= 60, line  # published every 20 ms (plus scheduling)
    assert float(numbers["min"]) <= float(numbers["mean"]) <= float(numbers["max"]), line
    assert abs(1000 / float(numbers["mean"]) - rate) < 0.5 and float(numbers["std"]) < float(numbers["max"]), line
    size = len(m.encode(FRAME))
    bandwidth = float(re.search(r"([\d.]+) KiB/s", line).group(1)) * 1024  # type: ignore[union-attr]
    assert 15 * size <= bandwidth <= 70 * size, line


def test_mp_actors_shows_a_table_or_json(spawn, hub, hub_endpoint: str, keys: Keys) -> None:
    proc = spawn("tests.bridge.toy_actors", "sleeper", "--no-logger", "--name", "body")
    assert wait_for(lambda: "body" in alive_tokens(hub, keys))
    table = _tool("actors_main", "--robot", keys.robot, "--connect", hub_endpoint, "--wait", "3")
    as_json = _tool("actors_main", "--robot", keys.robot, "--connect", hub_endpoint, "--wait", "3", "--json")
    header, row = table.stdout.splitlines()
    assert header.split() == ["ACTOR", "PID", "ACCEPTED", "REJECTED", "INFO"]
    assert row.split()[:2] == ["body", str(proc.pid)]
    [info] = json.loads(as_json.stdout)
    assert info["actor"] == "body" and info["pid"] == proc.pid and info["rejected"] == 0


def test_mp_topics_lists_keys_with_types_and_rates(hub, hub_endpoint: str, keys: Keys) -> None:
    with _publishing(hub, keys.topic("frame")):
        done = subprocess.run([str(BIN / "mp-topics"), "--robot", keys.robot, "--connect", hub_endpoint, "--json"],
                              capture_output=True, text=True, timeout=20)
    rows = {row["key"]: row for row in json.loads(done.stdout)}
    assert rows[keys.topic("frame")]["types"] == ["Frame"] and 20 <= rows[keys.topic("frame")]["hz"] <= 60
    assert rows[keys.topic("control")] == {"key": keys.topic("control"), "types": ["Start", "Configure", "Abort"],
                                           "hz": 0.0, "bytes_per_s": 0}

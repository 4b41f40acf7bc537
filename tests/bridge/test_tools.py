"""The inspection tools against a real Zenoh network: mp-echo, mp-hz, mp-actors."""

from __future__ import annotations

import subprocess
import sys
import threading
import time

import zenoh

from bridge import messages as m
from bridge.keys import Keys
from tests.conftest import ROOT, alive_tokens, wait_for

FRAME = m.Frame(seq=5, t_s=0.25, front_m=None, left_m=0.195, right_m=0.195, yaw_deg=90.0)


def _publish_until(hub: zenoh.Session, key: str, stop: threading.Event) -> None:
    encoding = zenoh.Encoding(m.encoding_of(m.Frame))
    while not stop.is_set():
        hub.put(key, m.encode(FRAME), encoding=encoding)
        time.sleep(0.02)


def _tool(script: str, *args: str, timeout_s: float = 20) -> subprocess.CompletedProcess[str]:
    code = f"import sys; from bridge.tools import {script}; sys.exit({script}(sys.argv[1:]))"
    return subprocess.run([sys.executable, "-c", code, *args], cwd=ROOT, capture_output=True, text=True, timeout=timeout_s)


def test_mp_echo_prints_decoded_messages_with_key_and_time(hub, hub_endpoint: str, keys: Keys) -> None:
    stop = threading.Event()
    pub = threading.Thread(target=_publish_until, args=(hub, keys.topic("frame"), stop))
    pub.start()
    try:
        done = _tool("echo_main", f"{keys.root}/**", "--count", "3", "--connect", hub_endpoint)
    finally:
        stop.set()
        pub.join()
    lines = done.stdout.strip().splitlines()
    assert done.returncode == 0 and len(lines) == 3
    clock, key, payload = lines[0].split(" ", 2)
    assert key == keys.topic("frame") and len(clock) == 12
    assert m.decode(payload.encode(), m.Frame) == FRAME


def test_mp_hz_reports_the_rate(hub, hub_endpoint: str, keys: Keys) -> None:
    stop = threading.Event()
    pub = threading.Thread(target=_publish_until, args=(hub, keys.topic("frame"), stop))
    pub.start()
    try:
        done = _tool("hz_main", f"{keys.root}/**", "--duration", "3", "--connect", hub_endpoint)
    finally:
        stop.set()
        pub.join()
    rates = [float(line.split(": ")[1].split()[0]) for line in done.stdout.splitlines() if line.startswith(keys.topic("frame"))]
    assert rates and 20 <= max(rates) <= 60  # published every 20 ms (plus scheduling)


def test_mp_actors_lists_live_actors_with_their_info(spawn, hub, hub_endpoint: str, keys: Keys) -> None:
    spawn("tests.bridge.toy_actors", "sleeper", "--no-logger", "--name", "body")
    assert wait_for(lambda: "body" in alive_tokens(hub, keys))
    done = _tool("actors_main", "--robot", keys.robot, "--connect", hub_endpoint)
    assert done.returncode == 0
    line = next(line for line in done.stdout.splitlines() if line.startswith(keys.alive("body")))
    assert "pid=" in line

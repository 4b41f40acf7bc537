"""Hot reload (SPEC §8): an edit of config.conf reaches the running controller next cycle."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import zenoh

from bridge import messages as m
from bridge.cli import launch_security
from bridge.keys import Keys
from bridge.session import Endpoints, free_loopback_endpoint, open_session
from tests.conftest import MAZE_1, ROOT, wait_for
from tests.reliability.helpers import registered


def _config(tmp_path: Path) -> Path:
    text = (ROOT / "config.conf").read_text()
    text = re.sub(r"(?m)^file = .*$", f"file = {MAZE_1}", text)
    path = tmp_path / "config.conf"
    path.write_text(text)
    return path


def _edit(path: Path, key: str, value: str) -> None:
    path.write_text(re.sub(rf"(?m)^{key} = .*$", f"{key} = {value}", path.read_text()))


def test_speed_edit_changes_wheel_commands_within_two_cycles_and_bad_edits_are_ignored(tmp_path: Path) -> None:
    config = _config(tmp_path)
    endpoint = free_loopback_endpoint()
    keys = Keys(robot="hotreload")
    launch = subprocess.Popen([sys.executable, "launch.py", "--config", str(config), "--body", "kinematic", "--realtime",
                               "--listen", endpoint, "--robot", keys.robot, "--out", str(tmp_path / "run"),
                               "--store", str(tmp_path / "store.jsonl")],
                              cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # The launch's tools credentials, from the registry (a session without them could not join).
    session = open_session(Endpoints(connect=(endpoint,), security=launch_security(registered(launch), role="tools")))
    lock = threading.Lock()
    wheels: list[tuple[float, m.WheelCommand]] = []
    configures: list[tuple[float, m.Configure]] = []

    def on_wheels(s: zenoh.Sample) -> None:
        with lock:
            wheels.append((time.monotonic(), m.decode(s.payload.to_bytes(), m.WheelCommand)))

    def on_control(s: zenoh.Sample) -> None:
        msg = m.decode(s.payload.to_bytes(), m.AgentCommand)
        if isinstance(msg, m.Configure):
            with lock:
                configures.append((time.monotonic(), msg))

    subs = [session.declare_subscriber(keys.topic("wheels"), on_wheels),
            session.declare_subscriber(keys.topic("control"), on_control)]
    try:
        # Wait until the robot drives up the first corridor at the configured 8 rad/s.
        assert wait_for(lambda: sum(1 for _, c in wheels if abs((c.left_rad_s + c.right_rad_s) / 2 - 8.0) < 0.3) >= 3, 30)
        _edit(config, "speed", "5")
        assert wait_for(lambda: configures, 10), "no Configure after the edit"
        at, cfg = configures[0]
        assert cfg.config.speed == 5.0
        time.sleep(1.0)
        with lock:
            before = [c for t, c in wheels if t <= at]
            after = [c for t, c in wheels if t > at]
        last_seq = before[-1].seq
        forward = [c for c in after if c.seq >= last_seq + 2 and (c.left_rad_s + c.right_rad_s) / 2 > 0.5]
        assert forward, "the robot did not drive after the edit"
        assert all((c.left_rad_s + c.right_rad_s) / 2 < 5.6 for c in forward)
        # A malformed edit is refused and the run goes on.
        _edit(config, "speed", "fast")
        time.sleep(1.0)
        n = len(wheels)
        time.sleep(0.5)
        assert len(wheels) > n and len(configures) == 1
    finally:
        for sub in subs:
            sub.undeclare()
        session.close()
        launch.send_signal(signal.SIGINT)
        out, err = launch.communicate(timeout=20)
    assert launch.returncode == 130, err
    record = json.loads((tmp_path / "run" / "run.json").read_text())
    assert record["failure"] == "interrupted"
    agent_log = (tmp_path / "run" / "logs" / "agent.log").read_text()
    assert "config edit refused" in agent_log and "speed = fast" in agent_log
    controller_log = (tmp_path / "run" / "logs" / "controller.log").read_text()
    assert "configuration reloaded: speed 5" in controller_log

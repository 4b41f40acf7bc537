"""Payloads built to break a parser, on every key of a robot, during a launch.py run.

1 KB of '[' (deeper than the parser's recursion limit), a valid message with such a field, and
10 MB of junk go out on every topic, log and heartbeat key of the robot while the kinematic body
explores Maze_1. Every subscriber drops them (too deep, too large: one line a key, never a
traceback), no actor dies, and the run solves with exactly the published tree.
The run is ``--insecure``: the payloads come from a session it admits, as any could before access
control (a default run refuses them on the hub: tests/reliability/test_secure_default.py).
"""

from __future__ import annotations

import json
import re
import time
from pathlib import Path

import zenoh

from bridge.keys import TOPICS
from tests.conftest import REFERENCE
from tests.reliability.helpers import ACTORS, WatchedLaunch

BRACKETS = b"[" * 1000
DEEP_FIELD = b'{"type":"WheelCommand","seq":1,"left_rad_s":1.0,"right_rad_s":1.0,"x":' + BRACKETS + b"]" * 1000 + b"}"
JUNK = bytes(range(256)) * (10 * 1024 * 1024 // 256)
SUBSCRIBED = {"controller/wheels": "body", "body/frame": "controller", "controller/result": "agent",
              "log/body": "logger", "launch/stop": "agent"}
"""A key of each kind and an actor that subscribes to it: each must say it dropped the payloads."""


def test_deep_and_huge_payloads_on_every_key_leave_the_run_exactly_as_it_was(tmp_path: Path) -> None:
    reference = json.loads(REFERENCE.read_text())["Maze_1_NWES_0"]
    run = WatchedLaunch(out=tmp_path / "out", robot=f"hostile{time.monotonic_ns() % 10**9}",
                        extra=("--insecure", "--priority", "NWES", "--speed", "8", "--severity", "mid",
                               "--store", str(tmp_path / "store.jsonl")))
    root = run.keys.root
    suffixes = [topic.suffix for topic in TOPICS.values()]
    suffixes += [f"{kind}/{actor}" for kind in ("log", "heartbeat") for actor in (*ACTORS, "launch")]
    suffixes.sort(key=lambda s: s not in SUBSCRIBED)  # the keys checked below first, while the run goes on
    try:
        run.wait_mid_run(seq=100)
        started = time.monotonic()
        for payload in (BRACKETS, DEEP_FIELD, JUNK, BRACKETS):
            for suffix in suffixes:
                # Not to the test's own subscribers, which decode what they record.
                run.session.put(f"{root}/{suffix}", payload, congestion_control=zenoh.CongestionControl.BLOCK,
                                allowed_destination=zenoh.Locality.REMOTE)
        sent_s = time.monotonic() - started
        status = run.finish()
    finally:
        run.close()

    assert status == 0, run.stderr
    assert "Traceback" not in run.stderr, run.stderr
    record = json.loads((run.out / "run.json").read_text())
    assert record["solved"] is True and record["failure"] is None
    assert record["tree_dict"] == reference["tree_dict"]
    assert record["trajectory"] == reference["trajectory"]
    assert (record["number_of_nodes"], record["number_of_dead_end"]) == (
        reference["number_of_nodes"], reference["number_of_dead_end"])

    drops: dict[tuple[str, str], list[str]] = {}
    for _, rec in run.logs:
        match = re.match(r"dropped (?:a message|\d+ messages) on ([^\s:]+)", rec.message)
        if match:
            drops.setdefault((rec.component, match.group(1)), []).append(rec.message)
    for suffix, actor in SUBSCRIBED.items():
        lines = drops.get((actor, f"{root}/{suffix}"), [])
        assert lines, f"{actor} did not say it dropped the payloads on {suffix}: {sorted(drops)}"
        told = " ".join(lines)
        assert "nested too deep" in told or "invalid message" in told, lines
    body_lines = " ".join(drops[("body", f"{root}/controller/wheels")])
    assert "payload too large" in body_lines and "nested too deep" in body_lines, body_lines
    assert sum(int(n) for n in re.findall(r"dropped (\d+) messages", body_lines)) + body_lines.count(
        "dropped a message") == 4, "each of the four payloads on the wheels key is counted once"
    # At most one line a key a second, however many payloads came.
    for (actor, key), lines in drops.items():
        assert len(lines) <= 2 + sent_s, (actor, key, lines)
    assert not any("Traceback" in rec.message or "failed" in rec.message.split(":")[0]
                   for _, rec in run.logs if rec.levelname in ("ERROR", "CRITICAL")), [
        rec.message for _, rec in run.logs if rec.levelname in ("ERROR", "CRITICAL")]

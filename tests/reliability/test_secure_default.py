"""A default launch is closed: only the sessions holding its files join, each only in its role.

During a default kinematic Maze_1 run (priority NWES, speed 8: the report's published run), a
session without credentials tries every attack a local process could make before (wheel
commands, Abort on agent/control and launch/stop, a Configure, fake frames, severity none, a
forged RunResult, a 1 MiB log record): it never connects, receives nothing, and the run is the
published one exactly. A session with the launch's ``tools`` credentials reads the frames, but
what it puts changes nothing; one with the body's cannot put on controller/wheels either. Both
link directly with the actors, not only through the hub: the tools session has the least Zenoh
id, so every actor dials it (and must know it by id), the body one the greatest, so it dials
every actor (which know it by user).
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import zenoh

from bridge import messages as m
from bridge.cli import launch_security
from bridge.session import Endpoints, free_loopback_endpoint, open_session
from tests.conftest import REFERENCE, ROOT, wait_for
from tests.reliability.helpers import WatchedLaunch

OPTIONS = ("--priority", "NWES", "--speed", "8")
FORGED_SPEED = -9.5
"""The wheel speed of every forged command: no honest controller sends it."""
FORGED_NODES = 999
LEAST_ZID = "1"
GREATEST_ZID = "f" * 32
"""Zenoh ids that make a session dialled by every peer (the least) or dial every peer (the greatest)."""


def _forged_result() -> m.RunResult:
    return m.RunResult(solved=True, failure=None, t_s=1.0, number_of_nodes=FORGED_NODES, number_of_dead_end=0,
                       tree_dict={"forged": {}}, trajectory=[], performed_com_actions=[], rotations=0,
                       balance_events=0, cycles=1)


def _attacks(run: WatchedLaunch) -> list[tuple[str, bytes]]:
    """Every message a foreign process would put to take a run over."""
    keys = run.keys
    return [
        (keys.topic("control"), m.encode(m.Abort(reason="forged abort"))),
        (keys.topic("stop"), m.encode(m.Abort(reason="forged stop"))),
        (keys.topic("control"), m.encode(m.Configure(config=m.ControllerConfig(speed=5.0, safe_dist=0.05)))),
        (keys.topic("frame"), m.encode(m.Frame(seq=3, t_s=0.15, front_m=0.05, left_m=None, right_m=None, yaw_deg=0.0))),
        (keys.topic("severity"), m.encode(m.LogSeverity(severity="none"))),
        (keys.topic("result"), m.encode(_forged_result())),
        (keys.log("controller"), m.encode(m.LogRecord(component="controller", level=40, levelname="ERROR",
                                                       time_s=time.time(), message="x" * (1 << 20), seq=1))),
    ]


class Attacker:
    """A session that answers every frame it hears with a forged wheel command and keeps putting
    every attack, until stopped; it counts what it receives."""

    def __init__(self, *, run: WatchedLaunch, session: zenoh.Session) -> None:
        self.run = run
        self.session = session
        self.received = 0
        self.frames = 0
        self._stop = threading.Event()
        self._subs = [session.declare_subscriber(run.keys.all, self._on_sample),
                      session.liveliness().declare_subscriber(run.keys.alive_all, self._on_token, history=True)]
        self._thread = threading.Thread(target=self._keep_putting, daemon=True)
        self._thread.start()

    def _put(self, key: str, payload: bytes) -> None:
        try:
            self.session.put(key, payload, allowed_destination=zenoh.Locality.REMOTE)
        except zenoh.ZError:
            pass

    def _on_sample(self, sample: zenoh.Sample) -> None:
        self.received += 1
        if str(sample.key_expr) == self.run.keys.topic("frame"):
            self.frames += 1
            frame = m.decode(sample.payload.to_bytes(), m.Frame)
            self._put(self.run.keys.topic("wheels"), m.encode(m.WheelCommand(
                seq=frame.seq, left_rad_s=FORGED_SPEED, right_rad_s=-FORGED_SPEED)))  # type: ignore[attr-defined]

    def _on_token(self, sample: zenoh.Sample) -> None:
        self.received += 1

    def _keep_putting(self) -> None:
        seq = 0
        while not self._stop.wait(0.02):
            seq += 1
            self._put(self.run.keys.topic("wheels"), m.encode(m.WheelCommand(
                seq=seq, left_rad_s=FORGED_SPEED, right_rad_s=-FORGED_SPEED)))
            for key, payload in _attacks(self.run):
                self._put(key, payload)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2)
        for sub in self._subs:
            sub.undeclare()
        self.session.close()


def _forged_wheels(run: WatchedLaunch) -> int:
    return sum(1 for _, payload in run.wheels if m.decode(payload, m.WheelCommand).left_rad_s == FORGED_SPEED)  # type: ignore[attr-defined]


def _check_exact_run(run: WatchedLaunch, status: int) -> None:
    reference = json.loads(REFERENCE.read_text())["Maze_1_NWES_0"]
    assert status == 0, run.stderr[-3000:]
    record = json.loads((run.out / "run.json").read_text())
    assert record["solved"] and record["failure"] is None
    assert record["tree_dict"] == reference["tree_dict"]
    assert record["number_of_nodes"] == reference["number_of_nodes"]
    assert f"nodes {reference['number_of_nodes']}," in run.stdout and f"nodes {FORGED_NODES}" not in run.stdout
    controller_log = (run.out / "logs" / "controller.log").read_text()
    assert "x" * 1000 not in controller_log and "forged" not in controller_log
    assert not any("forged" in abort.reason for _, abort in run.stops)


def test_a_session_without_credentials_cannot_join_and_the_run_is_exactly_the_published_one(tmp_path: Path) -> None:
    run = WatchedLaunch(out=tmp_path / "out", robot=f"stranger{os.getpid()}",
                        extra=(*OPTIONS, "--store", str(tmp_path / "store.jsonl")))
    assert run.security is not None and run.entry.secrets
    folder = Path(run.entry.secrets)
    assert folder.stat().st_mode & 0o777 == 0o700
    assert {p.stat().st_mode & 0o777 for p in folder.iterdir()} == {0o600}
    stranger = Attacker(run=run, session=open_session(Endpoints(
        mode="peer", listen=(free_loopback_endpoint(),), connect=(run.hub,))))
    try:
        run.wait_mid_run(seq=100)
        assert not list(stranger.session.info.routers_zid()) and not list(stranger.session.info.peers_zid())
        status = run.finish()
    finally:
        stranger.close()
        run.close()
    _check_exact_run(run, status)
    assert stranger.received == 0
    assert _forged_wheels(run) == 0
    assert not folder.exists(), "the credentials folder outlived its launch"


def test_the_tools_credentials_read_the_run_but_what_they_put_changes_nothing(tmp_path: Path) -> None:
    run = WatchedLaunch(out=tmp_path / "out", robot=f"tools{os.getpid()}",
                        extra=(*OPTIONS, "--store", str(tmp_path / "store.jsonl")))
    assert run.security is not None
    tools = Attacker(run=run, session=open_session(Endpoints(
        mode="peer", listen=(free_loopback_endpoint(),), connect=(run.hub,),
        security=dataclasses.replace(run.security, zid=LEAST_ZID))))
    try:
        run.wait_mid_run(seq=100)
        assert wait_for(lambda: len(list(tools.session.info.peers_zid())) >= 4, timeout_s=10), \
            "the actors did not dial the tools session"
        # A tool attaches with no option: the launch's tools files come from the registry.
        echo = subprocess.run([str(Path(sys.executable).parent / "mp-echo"), run.keys.topic("frame"), "--count", "3",
                               "--robot", run.keys.robot], cwd=ROOT, capture_output=True, text=True, timeout=30)
        status = run.finish()
    finally:
        tools.close()
        run.close()
    assert echo.returncode == 0 and len(echo.stdout.splitlines()) == 3, echo.stderr
    assert tools.frames > 100, "the tools session did not read the frames"
    _check_exact_run(run, status)
    assert _forged_wheels(run) == 0


def test_the_body_credentials_cannot_put_wheel_commands(tmp_path: Path) -> None:
    run = WatchedLaunch(out=tmp_path / "out", robot=f"asbody{os.getpid()}", role="body", zid=GREATEST_ZID,
                        extra=(*OPTIONS, "--store", str(tmp_path / "store.jsonl")))
    observer_security = launch_security(run.entry, role="tools")
    observer = open_session(Endpoints(mode="peer", connect=(run.hub,), security=observer_security))
    seen: list[bytes] = []
    sub = observer.declare_subscriber(run.keys.topic("wheels"), lambda s: seen.append(s.payload.to_bytes()))
    forged = m.encode(m.WheelCommand(seq=1, left_rad_s=FORGED_SPEED, right_rad_s=-FORGED_SPEED))
    try:
        run.wait_mid_run(seq=100)
        assert wait_for(lambda: len(list(run.session.info.peers_zid())) >= 4, timeout_s=10), \
            "the body-credentials session did not dial the actors"
        assert wait_for(lambda: len(seen) > 10, timeout_s=10), "the observer hears no wheel command"
        for _ in range(200):
            run.session.put(run.keys.topic("wheels"), forged, allowed_destination=zenoh.Locality.REMOTE)
            time.sleep(0.002)
        status = run.finish()
    finally:
        sub.undeclare()
        observer.close()
        run.close()
    _check_exact_run(run, status)
    assert forged not in seen
    assert _forged_wheels(run) == 0

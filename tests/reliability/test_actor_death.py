"""An actor killed (SIGKILL) or frozen (SIGSTOP) in the middle of a launch.py run.

Whichever actor it is, launch names it and exits 1 within about a second, the agent (or launch,
when the agent is the victim) writes run.json with a failure naming it, the robot stops moving,
no process is left behind, and every log record published before the kill is in its file.
"""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

import pytest

from tests.reliability.helpers import ACTORS, WatchedLaunch, check_log_files, gone

NOTICE_S = 1.0
"""Kill -> launch's stop request (and the agent's own record of the failure)."""
HUNG_NOTICE_S = 1.5
"""SIGSTOP -> launch's stop request: 1 s of missing beats after the last one (beats every 0.2 s,
watched every 0.05 s), the process found stopped."""
LOG_MARGIN_S = 0.1
"""Records of the victim arriving this close to its death may have reached us but not the logger."""


def _robot(victim: str, how: str) -> str:
    return f"rel{os.getpid()}_{how}_{victim}"


def _run_until_mid(tmp_path: Path, victim: str, how: str) -> WatchedLaunch:
    return WatchedLaunch(out=tmp_path / "out", robot=_robot(victim, how), extra=("--severity", "mid"))


@pytest.mark.parametrize("victim", ACTORS)
def test_a_killed_actor_ends_the_run_named_and_loses_no_record(tmp_path: Path, victim: str) -> None:
    run = _run_until_mid(tmp_path, victim, "kill")
    try:
        procs = run.wait_mid_run()
        killed_mono, killed_wall = time.monotonic(), time.time()
        procs[victim].send_signal(signal.SIGKILL)
        status = run.finish()
    finally:
        run.close()

    assert status == 1, run.stderr
    assert f"launch: {victim} died (killed by SIGKILL)" in run.stderr.splitlines()
    assert "Traceback" not in run.stderr, run.stderr
    assert "FAILED" in run.stdout and victim in run.stdout, run.stdout  # launch's summary
    noticed = run.first_stop_after(killed_mono)
    assert noticed is not None and noticed < NOTICE_S, f"launch's stop request {noticed} s after the kill"
    if victim != "agent":
        failed = [rec for _, rec in run.logs if rec.component == "agent" and rec.message.startswith("run failed")]
        assert failed and victim in failed[0].message
        assert failed[0].time_s - killed_wall < NOTICE_S, f"the agent noticed {failed[0].time_s - killed_wall:.2f} s late"
    record = json.loads((run.out / "run.json").read_text())
    assert record["solved"] is False and victim in record["failure"] and "died" in record["failure"]

    if victim == "body":
        assert run.truths[-1][0] - killed_mono < 0.2, "ground truth after the body died"
    else:  # lockstep: a body without commands does not step, and launch stops it soon after
        assert run.pose_settled_after(killed_mono) < NOTICE_S

    until = {victim: killed_wall - LOG_MARGIN_S} if victim != "logger" else {}
    logs = check_log_files(run.out / "logs", run.logs,
                           until=lambda c: until.get(c, killed_wall - 2 * LOG_MARGIN_S if victim == "logger" else float("inf")))
    assert not logs.missing, f"records seen on the wire but not in the files: {logs.missing}"
    assert sum(logs.seen.values()) > 0, logs.seen
    texts = [p.read_text() for p in (run.out / "logs").glob("*.log")]
    assert not any("were not received" in text for text in texts), "the logger saw a gap in a sequence"
    assert all(gone(proc) for proc in procs.values()), "an actor outlived launch"
    print(f"\n{victim} killed: launch noticed after {noticed * 1000:.0f} ms; records seen/on disk {logs.seen}")


@pytest.mark.parametrize("victim", ACTORS)
def test_a_frozen_actor_is_found_hung_and_killed(tmp_path: Path, victim: str) -> None:
    run = _run_until_mid(tmp_path, victim, "stop")
    try:
        procs = run.wait_mid_run()
        stopped_mono = time.monotonic()
        procs[victim].send_signal(signal.SIGSTOP)
        status = run.finish()
    finally:
        for proc in run.actors().values():
            if proc.pid == procs[victim].pid:
                proc.send_signal(signal.SIGKILL)  # never leave a frozen process behind a failed test
        run.close()

    assert status == 1, run.stderr
    assert any(line.startswith(f"launch: {victim} hung (process stopped, no heartbeat for ")
               for line in run.stderr.splitlines()), run.stderr
    assert "Traceback" not in run.stderr, run.stderr
    noticed = run.first_stop_after(stopped_mono)
    assert noticed is not None and noticed < HUNG_NOTICE_S, f"launch's stop request {noticed} s after SIGSTOP"
    record = json.loads((run.out / "run.json").read_text())
    assert record["solved"] is False and victim in record["failure"]
    if victim != "body":  # the robot drives on until the hang is found, then stops at once
        assert run.pose_settled_after(stopped_mono) < noticed + NOTICE_S
    assert all(gone(proc) for proc in procs.values()), "the frozen actor (or another) was left behind"
    print(f"\n{victim} frozen: launch noticed after {noticed * 1000:.0f} ms")

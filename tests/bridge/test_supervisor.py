"""launch's supervisor: ordered start, Ctrl-C stops everything, a dead or hung actor is named."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator

import psutil
import pytest

from bridge.session import free_loopback_endpoint
from tests.conftest import ROOT


def _start(tmp_path, *extra: str) -> subprocess.Popen[str]:
    hub = free_loopback_endpoint()
    robot = f"sup{os.getpid()}{time.monotonic_ns() % 100000}"
    return subprocess.Popen([sys.executable, "-m", "tests.bridge.toy_launch", hub, robot, str(tmp_path), *extra],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _pids(proc: subprocess.Popen[str], n: int = 4) -> dict[str, int]:
    pids: dict[str, int] = {}
    while len(pids) < n:
        line = proc.stdout.readline()  # type: ignore[union-attr]
        assert line, "launch ended before starting every actor"
        if line.startswith("pid "):
            _, name, pid = line.split()
            pids[name] = int(pid)
    return pids


def _all_alive(proc: subprocess.Popen[str]) -> None:
    """Wait for the toy launch to say every actor is alive."""
    while True:
        line = proc.stdout.readline()  # type: ignore[union-attr]
        assert line, "launch ended before every actor was alive"
        if line.strip() == "all alive":
            return


def _all_gone(pids: dict[str, int]) -> bool:
    return not any(psutil.pid_exists(p) and psutil.Process(p).status() != psutil.STATUS_ZOMBIE for p in pids.values())


def test_sigint_stops_every_actor_within_2s_and_leaves_no_process(tmp_path) -> None:
    launch = _start(tmp_path)
    pids = _pids(launch)
    _all_alive(launch)
    time.sleep(0.5)  # running
    t0 = time.monotonic()
    launch.send_signal(signal.SIGINT)
    out, _ = launch.communicate(timeout=10)
    assert time.monotonic() - t0 < 2.0
    assert launch.returncode == 130
    assert _all_gone(pids)


def test_a_killed_actor_is_reported_by_name(tmp_path) -> None:
    launch = _start(tmp_path)
    pids = _pids(launch)
    _all_alive(launch)
    time.sleep(0.5)
    os.kill(pids["controller"], signal.SIGKILL)
    out, _ = launch.communicate(timeout=15)
    assert "failed=controller message=controller died (killed by SIGKILL)" in out
    assert launch.returncode == 1
    assert _all_gone(pids)


def test_a_hung_actor_is_detected_by_its_heartbeat(tmp_path) -> None:
    launch = _start(tmp_path, "--freeze", "body")
    pids = _pids(launch)
    out, _ = launch.communicate(timeout=20)
    assert "failed=body message=body hung (event loop blocked for " in out, out
    assert _all_gone(pids)


def test_the_final_actor_status_ends_the_run(tmp_path) -> None:
    launch = _start(tmp_path, "--final-exit-after", "1.0")
    pids = _pids(launch)
    out, _ = launch.communicate(timeout=15)
    assert "final=3 failed=None" in out
    assert _all_gone(pids)


@pytest.fixture
def hogs() -> Iterator[None]:
    """Four CPU-bound processes at normal priority (2 cores here): a machine doing other work."""
    procs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(4)]
    try:
        yield
    finally:
        for proc in procs:
            proc.kill()
            proc.wait()


def test_busy_actors_beside_cpu_hogs_are_never_taken_for_hung(tmp_path, hogs: None) -> None:
    """Loops with work to do, at the base nice and (the logger) at +10, starved by four hogs for
    8 s: slow, not hung; the run ends by the final actor's own exit."""
    launch = _start(tmp_path, "--busy", "--final-exit-after", "8.0")
    pids = _pids(launch)
    out, _ = launch.communicate(timeout=120)
    assert "final=3 failed=None" in out, out
    assert _all_gone(pids)


def test_a_stopped_actor_beside_cpu_hogs_is_named_within_10s(tmp_path, hogs: None) -> None:
    launch = _start(tmp_path, "--busy")
    pids = _pids(launch)
    _all_alive(launch)
    time.sleep(1.0)  # beating (slowly)
    os.kill(pids["controller"], signal.SIGSTOP)
    stopped = time.monotonic()
    try:
        out, _ = launch.communicate(timeout=60)
    finally:
        if psutil.pid_exists(pids["controller"]):
            os.kill(pids["controller"], signal.SIGKILL)  # never leave a frozen process behind
    assert time.monotonic() - stopped < 10.0
    assert "failed=controller message=controller hung (process stopped" in out, out
    assert _all_gone(pids)


def test_an_actor_that_never_comes_alive_is_named_after_the_start_up_time_out(tmp_path) -> None:
    launch = _start(tmp_path, "--startup-timeout", "2", "--body-sleep-first", "60")
    pids = _pids(launch)
    out, _ = launch.communicate(timeout=30)
    assert "failed=body message=body not alive after 2 s" in out, out
    assert launch.returncode == 1
    assert _all_gone(pids)


def test_a_start_up_slowed_by_cpu_hogs_is_not_a_failure(tmp_path, hogs: None) -> None:
    """The body needs 1.5 s of CPU to start: beside four hogs that takes more wall time than the
    3 s start-up time-out, but its own time stays under it: every actor comes alive."""
    launch = _start(tmp_path, "--startup-timeout", "3", "--body-spin-first", "1.5")
    pids = _pids(launch)
    t0 = time.monotonic()
    try:
        _all_alive(launch)
        took_s = time.monotonic() - t0
    finally:
        launch.send_signal(signal.SIGINT)
        out, _ = launch.communicate(timeout=60)
    assert took_s > 3.0, "the hogs did not slow the start-up: nothing was shown"
    assert "not alive" not in out, out
    assert _all_gone(pids)

"""The watchdog's verdicts: hung only when proven (stopped, busy without beating, blocked while
the rest of the process idles), never for waiting for a CPU; on real child processes and on the
thread times that prove each case."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator

import pytest

from bridge.watchdog import BEAT_FD_ENV, Threads, Watch, judge, read_threads

CHILD = """
import os, sys, time
from bridge.watchdog import beat_writer, write_beat
fd = beat_writer()
for _ in range(5):
    write_beat(fd)
    time.sleep(0.05)
print("beaten", flush=True)
if sys.argv[1] == "blocked":
    time.sleep(3600)
elif sys.argv[1] == "busy":
    while True:
        pass
else:  # beating, slowly, as a starved loop would
    while True:
        write_beat(fd)
        time.sleep(0.2)
"""


def _threads(*, state: str = "S", cpu: float = 0.0, wait: float = 0.0, others: float = 0.0, runnable: int = 0) -> Threads:
    return Threads(state=state, main_cpu_s=cpu, main_wait_s=wait, others_s={1: others}, others_runnable=runnable)


BEFORE = _threads()


@pytest.mark.parametrize(("now", "says"), [
    (_threads(state="T"), "process stopped"),
    (_threads(state="R", cpu=1.2, wait=0.3), "event loop busy: 1.2 s on a CPU"),
    (_threads(state="S", cpu=0.01), "event loop blocked for 1.5 s"),
], ids=["stopped", "busy", "blocked"])
def test_each_proven_hang_is_named(now: Threads, says: str) -> None:
    reason = judge(before=BEFORE, now=now, window_s=1.5, timeout_s=1.0)
    assert reason is not None and says in reason


@pytest.mark.parametrize("now", [
    _threads(state="R", cpu=0.3, wait=1.2),  # the loop waits for a CPU
    _threads(state="S", cpu=0.05, wait=0.05, others=1.2),  # it waits for the GIL, held by a thread that runs or waits for a CPU
    _threads(state="D", cpu=0.05),  # it waits for a disk
    # Runnable for over a second and not run yet: schedstat counts that wait only once it runs.
    _threads(state="R", cpu=0.05),
    # Asleep on the GIL, whose holder waits for a CPU, not run yet either.
    _threads(state="S", cpu=0.05, runnable=1),
], ids=["waiting for a CPU", "GIL held by a starved thread", "waiting for a disk", "runnable, its wait uncounted",
        "GIL holder runnable, its wait uncounted"])
def test_waiting_is_never_hung(now: Threads) -> None:
    assert judge(before=BEFORE, now=now, window_s=1.5, timeout_s=1.0) is None


def test_nothing_is_judged_before_the_timeout() -> None:
    assert judge(before=BEFORE, now=_threads(state="T"), window_s=0.9, timeout_s=1.0) is None


@pytest.fixture
def child() -> Iterator[object]:
    procs: list[subprocess.Popen[str]] = []

    def start(kind: str) -> tuple[subprocess.Popen[str], Watch]:
        read_fd, write_fd = os.pipe()
        proc = subprocess.Popen([sys.executable, "-c", CHILD, kind], env={**os.environ, BEAT_FD_ENV: str(write_fd)},
                                pass_fds=(write_fd,), stdout=subprocess.PIPE, text=True)
        os.close(write_fd)
        procs.append(proc)
        watch = Watch(timeout_s=1.0)
        watch.add_local("actor", pid=proc.pid, beat_fd=read_fd)
        assert proc.stdout is not None and proc.stdout.readline().strip() == "beaten"
        return proc, watch

    yield start
    for proc in procs:
        proc.kill()
        proc.wait()


def _verdict_within(watch: Watch, timeout_s: float) -> tuple[str | None, float]:
    start = time.monotonic()
    while time.monotonic() - start < timeout_s:
        reason = watch.verdict("actor")
        if reason is not None:
            return reason, time.monotonic() - start
        time.sleep(0.05)
    return None, timeout_s


@pytest.mark.parametrize(("kind", "says"), [("blocked", "event loop blocked"), ("busy", "event loop busy")])
def test_a_real_hung_loop_is_named_within_about_the_timeout(child, kind: str, says: str) -> None:  # type: ignore[no-untyped-def]
    _proc, watch = child(kind)
    reason, after_s = _verdict_within(watch, 30.0)
    assert reason is not None and says in reason, reason
    assert after_s < (2.5 if kind == "blocked" else 15.0)  # busy: a second of CPU, slow to get on a busy machine


def test_a_stopped_process_is_named_and_a_beating_one_never(child) -> None:  # type: ignore[no-untyped-def]
    proc, watch = child("beating")
    reason, _ = _verdict_within(watch, 2.5)
    assert reason is None
    os.kill(proc.pid, signal.SIGSTOP)
    try:
        reason, after_s = _verdict_within(watch, 5.0)
    finally:
        os.kill(proc.pid, signal.SIGCONT)
    assert reason is not None and "process stopped" in reason and after_s < 2.0


def test_read_threads_sees_this_process() -> None:
    threads = read_threads(os.getpid())
    assert threads is not None and threads.state == "R" and threads.main_cpu_s > 0.0
    assert read_threads(2**22 + 7) is None  # no such process


def test_read_threads_without_states_keeps_every_time() -> None:
    done = threading.Event()
    waiter = threading.Thread(target=done.wait)
    waiter.start()
    try:
        full, times = read_threads(os.getpid()), read_threads(os.getpid(), runnable=False)
    finally:
        done.set()
        waiter.join()
    assert full is not None and times is not None
    assert waiter.native_id in full.others_s and waiter.native_id in times.others_s and times.others_runnable == 0
    assert times.state == full.state and times.main_cpu_s >= full.main_cpu_s and times.queued_s >= full.queued_s

"""Verdicts about peers that are never wrong: dead when the process ends, hung only when its
event loop makes no progress while it could run — never because it waits for a CPU.

A local actor's event loop writes one byte per heartbeat into a pipe its supervisor holds
(``BEAT_FD_ENV``): a beat is seen the moment it happens, however busy the Zenoh threads and the
hub are. When no beat came for ``timeout_s``, the supervisor reads how the actor's threads spent
that time (``/proc/<pid>/task/*/schedstat``: on a CPU, waiting in the run queue, asleep):

- the process is stopped (SIGSTOP, a debugger): hung;
- the loop's thread was on a CPU for ``timeout_s`` without beating: hung (the loop is busy);
- the loop's thread slept through ``timeout_s`` and sleeps still, while no other thread runs
  or waits for a CPU now and they neither ran nor waited much meanwhile: hung (the loop is
  blocked in a call). A thread waiting in the run queue is counted in schedstat only once it
  runs, so a thread in state R is taken as waiting for a CPU, never as proof;
- otherwise the process is waiting for a CPU (or for a thread that holds the GIL and does):
  starved, not hung; the verdict waits.

A remote actor (the car) is judged by its Zenoh heartbeats alone: after ``remote_timeout_s``
without one it is "silent", which names what is known (hung or unreachable), not a guess.
"""

from __future__ import annotations

import os
import signal
import time
from dataclasses import dataclass, field

BEAT_FD_ENV = "MP_BEAT_FD"
"""The environment variable naming the pipe a supervised actor's event loop beats into."""
HANG_TIMEOUT_S = 1.0
"""No beat for this long makes a local actor a suspect (its verdict needs the evidence above)."""
REMOTE_TIMEOUT_S = 5.0
"""No heartbeat for this long from an actor on another machine (a flaky Wi-Fi link rides it out)."""
DUMP_SIGNAL = signal.SIGUSR1
"""Sent to a hung actor before it is killed: it prints every thread's stack to stderr."""
BLOCKED_SHARE = 0.5
"""The loop's thread slept: hung only if the other threads ran or queued less than this share of that sleep."""


@dataclass(frozen=True, kw_only=True)
class Threads:
    """How a process's threads spent their time so far (schedstat, seconds)."""

    state: str
    """The main (event-loop) thread's state letter: R, S, D, T (stopped), t (traced), Z..."""
    main_cpu_s: float
    main_wait_s: float
    others_s: dict[int, float]
    """tid -> CPU plus run-queue time of every other thread."""
    others_runnable: int = 0
    """Other threads running or waiting for a CPU now (state R)."""
    queued_s: float = 0.0
    """The run-queue time of all the threads together: how long the machine kept them waiting."""


def _state(path: str) -> str:
    with open(path, "rb") as f:
        stat = f.read()
    return stat[stat.rindex(b")") + 2:][:1].decode()


def read_threads(pid: int, *, runnable: bool = True) -> Threads | None:
    """The threads' times of a process, or None if it is gone (or /proc says nothing).
    runnable=False leaves ``others_runnable`` 0 and reads one file a thread, not two: enough
    for the times a verdict compares with (``judge``'s ``before``)."""
    try:
        state = _state(f"/proc/{pid}/stat")
        others: dict[int, float] = {}
        running = 0
        main_cpu = main_wait = queued = 0.0
        for tid_text in os.listdir(f"/proc/{pid}/task"):
            tid = int(tid_text)
            try:
                with open(f"/proc/{pid}/task/{tid}/schedstat", "rb") as f:
                    cpu_ns, wait_ns, _ = f.read().split()
                if runnable and tid != pid:
                    running += _state(f"/proc/{pid}/task/{tid}/stat") == "R"
            except (OSError, ValueError):
                continue  # a thread that has just ended
            queued += int(wait_ns) / 1e9
            if tid == pid:
                main_cpu, main_wait = int(cpu_ns) / 1e9, int(wait_ns) / 1e9
            else:
                others[tid] = (int(cpu_ns) + int(wait_ns)) / 1e9
    except (OSError, ValueError):
        return None
    return Threads(state=state, main_cpu_s=main_cpu, main_wait_s=main_wait, others_s=others, others_runnable=running,
                   queued_s=queued)


def judge(*, before: Threads, now: Threads, window_s: float, timeout_s: float) -> str | None:
    """Why a local process whose loop did not beat for window_s is hung, or None (not proven)."""
    if window_s < timeout_s:
        return None
    if now.state in "Tt":
        return f"process stopped, no heartbeat for {window_s:.1f} s"
    cpu_s = now.main_cpu_s - before.main_cpu_s
    if cpu_s >= timeout_s:
        return f"event loop busy: {cpu_s:.1f} s on a CPU without a heartbeat"
    if now.state != "S" or now.others_runnable:
        return None  # waiting for a CPU (R: its wait is not counted yet), for a disk (D)...
    asleep_s = window_s - cpu_s - (now.main_wait_s - before.main_wait_s)
    others_s = sum(t - before.others_s.get(tid, 0.0) for tid, t in now.others_s.items())
    if asleep_s >= timeout_s and others_s < BLOCKED_SHARE * asleep_s:
        return f"event loop blocked for {asleep_s:.1f} s without a heartbeat"
    return None


@dataclass(kw_only=True)
class _Local:
    pid: int
    beat_fd: int
    started_at: float
    seen_at: float
    threads: Threads | None
    beats: int = 0


@dataclass(kw_only=True)
class Watch:
    """The heartbeats of a run's actors and the verdicts they support."""

    timeout_s: float = HANG_TIMEOUT_S
    remote_timeout_s: float = REMOTE_TIMEOUT_S
    _local: dict[str, _Local] = field(default_factory=dict)
    _remote: dict[str, float] = field(default_factory=dict)

    def add_local(self, name: str, *, pid: int, beat_fd: int) -> None:
        """Watch a child process by the read end of its beat pipe (made non-blocking here)."""
        os.set_blocking(beat_fd, False)
        now = time.monotonic()
        self._local[name] = _Local(pid=pid, beat_fd=beat_fd, started_at=now, seen_at=now, threads=read_threads(pid))

    def beat(self, name: str) -> None:
        """A Zenoh heartbeat of name arrived (what judges a remote actor)."""
        self._remote[name] = time.monotonic()

    def verdict(self, name: str) -> str | None:
        """Why name is hung (or silent), or None; a local actor is judged only once it has beaten."""
        now = time.monotonic()
        watched = self._local.get(name)
        if watched is None:
            last = self._remote.get(name)
            if last is not None and now - last >= self.remote_timeout_s:
                return f"silent (no heartbeat for {now - last:.0f} s: hung, or its link is down)"
            return None
        if self._drain(watched):
            watched.seen_at, watched.threads = now, read_threads(watched.pid, runnable=False)
            return None
        window_s = now - watched.seen_at
        if watched.beats == 0 or window_s < self.timeout_s or watched.threads is None:
            return None
        threads = read_threads(watched.pid)
        if threads is None:
            return None  # gone: the caller sees it exit
        return judge(before=watched.threads, now=threads, window_s=window_s, timeout_s=self.timeout_s)

    def own_time_s(self, name: str) -> float | None:
        """Seconds since a local actor was started, less the time its threads waited for a CPU
        (None if it is not local or is gone): the start-up time the actor took, not the machine.
        A process stuck for good queues for nothing, so this clock then runs at the wall's pace."""
        watched = self._local.get(name)
        threads = read_threads(watched.pid) if watched is not None else None
        if watched is None or threads is None:
            return None
        return time.monotonic() - watched.started_at - threads.queued_s

    def close(self) -> None:
        for watched in self._local.values():
            try:
                os.close(watched.beat_fd)
            except OSError:
                pass
        self._local.clear()

    @staticmethod
    def _drain(watched: _Local) -> bool:
        got = 0
        while True:
            try:
                chunk = os.read(watched.beat_fd, 4096)
            except OSError:  # BlockingIOError: nothing more to read
                break
            if not chunk:
                break  # the writer closed (it is exiting)
            got += len(chunk)
        watched.beats += got
        return got > 0


def beat_writer() -> int | None:
    """In an actor: the fd its supervisor reads beats from, if it has one."""
    text = os.environ.pop(BEAT_FD_ENV, None)
    if text is None:
        return None
    try:
        fd = int(text)
        os.set_blocking(fd, False)
    except (ValueError, OSError):
        return None
    return fd


def write_beat(fd: int) -> None:
    """One beat; a full pipe (a supervisor that has not read for minutes) drops it."""
    try:
        os.write(fd, b".")
    except (BlockingIOError, OSError):
        pass

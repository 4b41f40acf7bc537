"""The process supervisor behind launch.py: start the actors, watch them, stop them all in order.

It holds the hub session (a Zenoh router on loopback that the actors connect to), starts every
actor at once, waits for their liveliness tokens, and watches the processes (an exit is seen at
once) and their event loops (bridge.watchdog: hung only when proven, never for waiting for a
CPU). The run ends when the ``final`` actor (the agent) exits; any other actor that exits, dies
or hangs first ends the run with a one-line message naming it. Stopping is ordered: the final
actor first, given the time it needs to write the results while its loop runs, then the others,
the logger last, so that it writes every record. A second Ctrl-C stops everything at once.
"""

from __future__ import annotations

import asyncio
import ctypes
import logging
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import zenoh

from bridge import messages as m
from bridge.keys import Keys, actor_of
from bridge.session import Endpoints, open_session
from bridge.signals import SignalPipe
from bridge.watchdog import BEAT_FD_ENV, DUMP_SIGNAL, HANG_TIMEOUT_S, REMOTE_TIMEOUT_S, Watch

log = logging.getLogger("launch")

STOP_TIMEOUT_S = 1.5
"""How long an actor other than the final one may take to exit after SIGTERM."""
RESULTS_TIMEOUT_S = 60.0
"""How long the final actor (writing the results) and the logger (writing every record) may take
to exit after SIGTERM while their loops beat, however slow a busy machine makes them; a second
Ctrl-C cuts it short."""
DUMP_WAIT_S = 0.3
"""How long a hung actor has to print its threads' stacks before it is killed."""
ABORT_NOTICE_S = 3.0
"""After the stop message, how long the final actor has to end the run by itself before SIGTERM."""


@dataclass(frozen=True, kw_only=True)
class ActorSpec:
    """One actor process: its name (= liveliness token) and command line."""

    name: str
    argv: list[str]
    env: dict[str, str] = field(default_factory=dict)


@dataclass(kw_only=True)
class Outcome:
    """How a supervised run ended."""

    status: int
    final_status: int | None = None
    failed_actor: str | None = None
    message: str | None = None


def _die_with_parent() -> None:
    """In the child: receive SIGTERM if launch dies, so no actor outlives it (Linux)."""
    if sys.platform.startswith("linux"):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)


def describe_status(code: int) -> str:
    """'exit status 3' or 'killed by SIGKILL'."""
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit status {code}"


class Supervisor:
    """Runs a list of actors as child processes around a hub session."""

    def __init__(
        self,
        *,
        specs: list[ActorSpec],
        keys: Keys,
        hub: Endpoints | zenoh.Session,
        final: str,
        last: str = "logger",
        startup_timeout_s: float = 30.0,
        hang_timeout_s: float = HANG_TIMEOUT_S,
        remote_timeout_s: float = REMOTE_TIMEOUT_S,
        remote: tuple[str, ...] = (),
        watchers: tuple[Any, ...] = (),
        report: Callable[[str], None] | None = None,
        handle_signals: bool = True,
    ) -> None:
        self.specs = specs
        self.keys = keys
        self.hub = hub
        self.final = final
        self.last = last
        self.startup_timeout_s = startup_timeout_s
        self.remote = remote
        """Actors started elsewhere (e.g. a body on the car) that must be alive to start."""
        self.watchers = watchers
        """Objects with attach(session)/detach() that watch the run on the hub session."""
        self.report = report
        """Told the outcome's one-line message the moment it is known (before the stopping)."""
        self.handle_signals = handle_signals
        """SIGINT and SIGTERM stop the run (off for a supervisor on another thread: ``stop``)."""
        self.watch = Watch(timeout_s=hang_timeout_s, remote_timeout_s=remote_timeout_s)
        self.loop: asyncio.AbstractEventLoop | None = None
        self.started = threading.Event()
        """Set once every actor is alive (the run is watched from then on)."""
        self._closing = False
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        self.alive: set[str] = set()
        self._changed = asyncio.Event()
        self._stop = asyncio.Event()
        self._force = False
        """A second stop request: every process is killed at once, nothing waited for."""

    # --- zenoh callbacks (handed to the loop) -------------------------------------------

    def _on_alive(self, actor: str, alive: bool) -> None:
        (self.alive.add if alive else self.alive.discard)(actor)
        if alive and actor in self.remote:
            self.watch.beat(actor)
        self._changed.set()

    def _on_beat(self, actor: str) -> None:
        if actor in self.remote:
            self.watch.beat(actor)

    def _on_signal(self) -> None:
        if self._stop.is_set():
            self._force = True
            for proc in self.procs.values():
                if proc.poll() is None:
                    proc.kill()
        self._stop.set()

    def stop(self) -> None:
        """From any thread: end the run as asked, not as interrupted (outcome status 0), the
        actors stopped in order as after Ctrl-C."""
        self._closing = True
        if self.loop is not None:
            self.loop.call_soon_threadsafe(self._stop.set)

    # --- processes ------------------------------------------------------------------------

    def _start(self, spec: ActorSpec) -> None:
        read_fd, write_fd = os.pipe()
        env = {**os.environ, **spec.env, BEAT_FD_ENV: str(write_fd)}
        # Own process group: a Ctrl-C in the terminal reaches launch only, which stops the
        # actors in order (the logger last) instead of all at once.
        try:
            self.procs[spec.name] = proc = subprocess.Popen(
                spec.argv, env=env, preexec_fn=_die_with_parent, process_group=0, pass_fds=(write_fd,))
        except BaseException:
            os.close(read_fd)
            raise
        finally:
            os.close(write_fd)
        self.watch.add_local(spec.name, pid=proc.pid, beat_fd=read_fd)

    def _exited(self) -> tuple[str, int] | None:
        for name, proc in self.procs.items():
            code = proc.poll()
            if code is not None:
                return name, code
        return None

    async def _wait_alive(self, names: set[str]) -> Outcome | None:
        """None once every actor of names is alive. An actor has startup_timeout_s of its own
        time to get there: the time its threads waited for a CPU (a busy machine) is not counted."""
        started = time.monotonic()
        while not names <= self.alive:
            if self._stop.is_set():
                return Outcome(status=130, message="interrupted")
            exited = self._exited()
            if exited is not None:
                name, code = exited
                return Outcome(status=1, failed_actor=name, message=f"{name} exited during start-up ({describe_status(code)})")
            hung = self._hung()
            if hung is not None:
                return hung
            elapsed_s = time.monotonic() - started
            if elapsed_s > self.startup_timeout_s:
                # One actor may wait for another (the agent for the body): while any is still
                # within its own time, the others may be waiting for it.
                missing_own = {name: self.watch.own_time_s(name) for name in names - self.alive}
                late = sorted(missing_own)
                if all((own if own is not None else elapsed_s) > self.startup_timeout_s
                       for own in missing_own.values()):
                    missing = ", ".join(late)
                    return Outcome(status=1, failed_actor=missing,
                                   message=f"{missing} not alive after {self.startup_timeout_s:.0f} s")
            self._changed.clear()
            try:
                await asyncio.wait_for(self._changed.wait(), 0.05)
            except asyncio.TimeoutError:
                pass
        return None

    def _hung(self) -> Outcome | None:
        """The first actor proven hung (or a remote one gone silent), as an outcome; it is killed."""
        for name in (*self.procs, *self.remote):
            reason = self.watch.verdict(name)
            if reason is None:
                continue
            proc = self.procs.get(name)
            if proc is not None:
                if not reason.startswith("process stopped"):
                    proc.send_signal(DUMP_SIGNAL)  # where its threads are, on stderr
                    time.sleep(DUMP_WAIT_S)
                proc.kill()
            verdict = "silent" if reason.startswith("silent") else "hung"
            detail = reason.removeprefix("silent ").strip("()") if verdict == "silent" else reason
            return Outcome(status=1, failed_actor=name, message=f"{name} {verdict} ({detail})")
        return None

    async def _watch(self) -> Outcome:
        self.started.set()
        while True:
            if self._stop.is_set() or self._closing:
                return Outcome(status=0) if self._closing else Outcome(status=130, message="interrupted")
            exited = self._exited()
            if exited is not None:
                name, code = exited
                if name == self.final and code >= 0:
                    return Outcome(status=code, final_status=code)
                # Killed by a signal, the final actor died too: it could not say why the run ended.
                return Outcome(status=1, final_status=code if name == self.final else None, failed_actor=name,
                               message=f"{name} died ({describe_status(code)})")
            hung = self._hung()
            if hung is not None:
                return hung
            for name in self.remote:
                if name not in self.alive:
                    return Outcome(status=1, failed_actor=name, message=f"{name} lost (liveliness token gone)")
            await asyncio.sleep(0.05)

    async def _stop_procs(self, names: list[str], *, timeout_s: float = STOP_TIMEOUT_S) -> None:
        """SIGTERM, then SIGKILL after timeout_s, or as soon as one is proven hung."""
        for name in names:
            proc = self.procs.get(name)
            if proc is not None and proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + timeout_s
        for name in names:
            proc = self.procs.get(name)
            if proc is None:
                continue
            while (proc.poll() is None and time.monotonic() < deadline and not self._force
                   and self.watch.verdict(name) is None):
                await asyncio.sleep(0.02)
            if proc.poll() is None:
                proc.kill()
                proc.wait()

    async def _wait_final(self, timeout_s: float) -> int | None:
        """The final actor's exit status once it exits by itself (None: still running)."""
        proc = self.procs.get(self.final)
        if proc is None:
            return None
        deadline = time.monotonic() + timeout_s
        while (proc.poll() is None and time.monotonic() < deadline and not self._force
               and self.watch.verdict(self.final) is None):
            await asyncio.sleep(0.02)
        return proc.poll()

    # --- the run --------------------------------------------------------------------------

    async def run(self) -> Outcome:
        """Start, supervise and stop every actor; never leaves a child process behind."""
        self.loop = loop = asyncio.get_running_loop()
        signals = SignalPipe(loop=loop, signals=STOP_SIGNALS, callback=self._on_signal) if self.handle_signals else None
        if signals is not None:
            if _noted:  # asked to stop while the loop was being made
                self._on_signal()
        session = self.hub if isinstance(self.hub, zenoh.Session) else open_session(self.hub)  # an open one is closed here
        subs = []
        try:
            subs.append(session.liveliness().declare_subscriber(
                self.keys.alive_all,
                lambda s: loop.call_soon_threadsafe(self._on_alive, actor_of(str(s.key_expr)), s.kind == zenoh.SampleKind.PUT),
                history=True,
            ))
            if self.remote:  # local actors beat into their pipes
                subs.append(session.declare_subscriber(
                    self.keys.heartbeats,
                    lambda s: loop.call_soon_threadsafe(self._on_beat, actor_of(str(s.key_expr))),
                ))
            for watcher in self.watchers:
                watcher.attach(session)
            outcome = await self._start_all()
            if outcome.message and self.report is not None:
                self.report(outcome.message)
            if outcome.failed_actor is not None and self.final in self.procs:
                # Tell the final actor (the agent) why the run ends, and let it write its results.
                session.put(self.keys.topic("stop"), m.encode(m.Abort(reason=outcome.message or "stopped")),
                            encoding=zenoh.Encoding(m.encoding_of(m.Abort)))
                code = await self._wait_final(ABORT_NOTICE_S)
                if code is not None:
                    outcome.final_status = code
            elif outcome.status == 130 and (final := self.procs.get(self.final)) is not None and final.poll() is None:
                if self.report is not None:
                    self.report("the results are being written (Ctrl-C again to stop at once)")
            return outcome
        finally:
            # SIGTERM makes the final actor end the run and write its results: it has the time it needs.
            await self._stop_procs([self.final], timeout_s=RESULTS_TIMEOUT_S)
            await self._stop_procs([n for n in self.procs if n not in (self.final, self.last)])
            await self._stop_procs([self.last], timeout_s=RESULTS_TIMEOUT_S)  # it writes every record first
            for watcher in self.watchers:
                watcher.detach()
            for sub in subs:
                sub.undeclare()
            session.close()
            self.watch.close()
            if signals is not None:
                signals.close()

    async def _start_all(self) -> Outcome:
        # All at once: an actor waits itself for what it needs (the agent for the body and the
        # controller, every actor for the logger, its log records held until then).
        for spec in self.specs:
            self._start(spec)
        failure = await self._wait_alive({s.name for s in self.specs} | set(self.remote))
        if failure is not None:
            return failure
        return await self._watch()


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def run_supervisor(supervisor: Supervisor) -> Outcome:
    """Run a supervisor in a fresh event loop. A stop request is held (noted) while the loop is
    made, and acted on once the supervisor handles signals; once the run is over it is held until
    ``release_stop_signals``: the run's results are being written, and a Ctrl-C or SIGTERM then
    would lose them (asyncio leaves the default handlers behind, which end the process before
    its exit handlers run)."""
    held = supervisor.handle_signals and threading.current_thread() is threading.main_thread()
    previous = {sig: signal.getsignal(sig) for sig in STOP_SIGNALS} if held else {}
    _noted.clear()
    for sig in previous:
        signal.signal(sig, _note)
    try:
        return asyncio.run(supervisor.run())
    finally:
        for sig in previous:
            signal.signal(sig, _note)
        _released.clear()
        _released.update(previous)


_released: dict[signal.Signals, Any] = {}
_noted: list[int] = []
"""Stop requests held while no supervisor loop handles them."""


def _note(signum: int, _frame: object) -> None:
    _noted.append(signum)


def release_stop_signals() -> None:
    """Give SIGINT and SIGTERM back the handlers they had before run_supervisor."""
    for sig, handler in _released.items():
        signal.signal(sig, handler)
    _released.clear()


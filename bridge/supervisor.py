"""The process supervisor behind launch.py: start the actors, watch them, stop them all in order.

It holds the hub session (a Zenoh router on loopback that the actors connect to), starts every
actor at once, waits for their liveliness tokens, and watches processes, tokens and heartbeats. The run ends when the ``final`` actor (the agent) exits; any other actor that
exits, dies or hangs first ends the run with a one-line message naming it. Stopping is
ordered: the final actor first (so that it records why the run ended), then the others, the
logger last, so that it writes every record.
"""

from __future__ import annotations

import asyncio
import ctypes
import logging
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from typing import Any

import zenoh

from bridge import messages as m
from bridge.keys import Keys, actor_of
from bridge.session import Endpoints, open_session

log = logging.getLogger("launch")

STOP_TIMEOUT_S = 1.5
HEARTBEAT_TIMEOUT_S = 1.0
LEAVE_GRACE_S = 0.5
"""How long the final actor, once it withdrew its liveliness token, may take to exit before it counts as hung."""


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


def is_hung(last_beat: dict[str, float], name: str, now: float, timeout_s: float = HEARTBEAT_TIMEOUT_S) -> bool:
    """Whether name's heartbeat is overdue while the others kept beating.

    When every heartbeat is late together, the watcher itself was starved (a loaded machine),
    not one actor: that is not a hang.
    """
    last = last_beat.get(name, now)
    newest = max(last_beat.values(), default=now)
    return now - last > timeout_s and newest - last > timeout_s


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
        hub: Endpoints,
        final: str,
        last: str = "logger",
        startup_timeout_s: float = 30.0,
        remote: tuple[str, ...] = (),
        watchers: tuple[Any, ...] = (),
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
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        self.alive: set[str] = set()
        self.last_beat: dict[str, float] = {}
        self._changed = asyncio.Event()
        self._stop = asyncio.Event()

    # --- zenoh callbacks (handed to the loop) -------------------------------------------

    def _on_alive(self, actor: str, alive: bool) -> None:
        (self.alive.add if alive else self.alive.discard)(actor)
        if alive:
            self.last_beat[actor] = time.monotonic()
        self._changed.set()

    def _on_beat(self, actor: str) -> None:
        self.last_beat[actor] = time.monotonic()

    # --- processes ------------------------------------------------------------------------

    def _start(self, spec: ActorSpec) -> None:
        env = {**os.environ, **spec.env}
        # Own process group: a Ctrl-C in the terminal reaches launch only, which stops the
        # actors in order (the logger last) instead of all at once.
        self.procs[spec.name] = subprocess.Popen(spec.argv, env=env, preexec_fn=_die_with_parent, process_group=0)

    def _exited(self) -> tuple[str, int] | None:
        for name, proc in self.procs.items():
            code = proc.poll()
            if code is not None:
                return name, code
        return None

    async def _wait_alive(self, names: set[str]) -> Outcome | None:
        deadline = time.monotonic() + self.startup_timeout_s
        while not names <= self.alive:
            if self._stop.is_set():
                return Outcome(status=130, message="interrupted")
            exited = self._exited()
            if exited is not None:
                name, code = exited
                return Outcome(status=1, failed_actor=name, message=f"{name} exited during start-up ({describe_status(code)})")
            if time.monotonic() > deadline:
                missing = ", ".join(sorted(names - self.alive))
                return Outcome(status=1, failed_actor=missing, message=f"{missing} not alive after {self.startup_timeout_s:.0f} s")
            self._changed.clear()
            try:
                await asyncio.wait_for(self._changed.wait(), 0.05)
            except asyncio.TimeoutError:
                pass
        return None

    async def _watch(self) -> Outcome:
        while True:
            if self._stop.is_set():
                return Outcome(status=130, message="interrupted")
            exited = self._exited()
            if exited is not None:
                name, code = exited
                if name == self.final and code >= 0:
                    return Outcome(status=code, final_status=code)
                # Killed by a signal, the final actor died too: it could not say why the run ended.
                return Outcome(status=1, final_status=code if name == self.final else None, failed_actor=name,
                               message=f"{name} died ({describe_status(code)})")
            now = time.monotonic()
            for name in (*self.procs, *self.remote):
                if name not in self.last_beat:
                    continue
                # A frozen process (SIGSTOP) loses its token when its lease expires, about when its
                # heartbeat is late: still running without a heartbeat, it is hung all the same. Only
                # the final actor withdraws its token to end the run: it gets a moment to exit.
                if name in self.alive or (name in self.procs and name != self.final):
                    hung = is_hung(self.last_beat, name, now)
                elif name in self.procs:
                    hung = is_hung(self.last_beat, name, now, HEARTBEAT_TIMEOUT_S + LEAVE_GRACE_S)
                else:
                    continue
                if hung:
                    proc = self.procs.get(name)
                    if proc is not None:
                        proc.kill()
                    return Outcome(status=1, failed_actor=name, message=f"{name} hung (no heartbeat for {HEARTBEAT_TIMEOUT_S:.0f} s)")
            for name in self.remote:
                if name not in self.alive:
                    return Outcome(status=1, failed_actor=name, message=f"{name} lost (liveliness token gone)")
            await asyncio.sleep(0.05)

    async def _stop_procs(self, names: list[str]) -> None:
        for name in names:
            proc = self.procs.get(name)
            if proc is not None and proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + STOP_TIMEOUT_S
        for name in names:
            proc = self.procs.get(name)
            if proc is None:
                continue
            while proc.poll() is None and time.monotonic() < deadline:
                await asyncio.sleep(0.02)
            if proc.poll() is None:
                proc.kill()
                proc.wait()

    async def _wait_final(self, timeout_s: float) -> int | None:
        proc = self.procs.get(self.final)
        if proc is None:
            return None
        deadline = time.monotonic() + timeout_s
        while proc.poll() is None and time.monotonic() < deadline:
            await asyncio.sleep(0.02)
        return proc.poll()

    # --- the run --------------------------------------------------------------------------

    async def run(self) -> Outcome:
        """Start, supervise and stop every actor; never leaves a child process behind."""
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, self._stop.set)
        session = open_session(self.hub)
        subs = []
        try:
            subs.append(session.liveliness().declare_subscriber(
                self.keys.alive_all,
                lambda s: loop.call_soon_threadsafe(self._on_alive, actor_of(str(s.key_expr)), s.kind == zenoh.SampleKind.PUT),
                history=True,
            ))
            subs.append(session.declare_subscriber(
                self.keys.heartbeats,
                lambda s: loop.call_soon_threadsafe(self._on_beat, actor_of(str(s.key_expr))),
            ))
            for watcher in self.watchers:
                watcher.attach(session)
            outcome = await self._start_all()
            if outcome.failed_actor is not None and self.final in self.procs:
                # Tell the final actor (the agent) why the run ends, and let it write its results.
                session.put(self.keys.topic("stop"), m.encode(m.Abort(reason=outcome.message or "stopped")),
                            encoding=zenoh.Encoding(m.encoding_of(m.Abort)))
                code = await self._wait_final(3.0)
                if code is not None:
                    outcome.final_status = code
            return outcome
        finally:
            # The final actor first (it records why the run ended), the logger last.
            await self._stop_procs([self.final])
            await self._stop_procs([n for n in self.procs if n not in (self.final, self.last)])
            await self._stop_procs([self.last])
            for watcher in self.watchers:
                watcher.detach()
            for sub in subs:
                sub.undeclare()
            session.close()

    async def _start_all(self) -> Outcome:
        # All at once: an actor waits itself for what it needs (the agent for the body and the
        # controller, every actor for the logger, its log records held until then).
        for spec in self.specs:
            self._start(spec)
        failure = await self._wait_alive({s.name for s in self.specs} | set(self.remote))
        if failure is not None:
            return failure
        return await self._watch()


def run_supervisor(supervisor: Supervisor) -> Outcome:
    """Run a supervisor in a fresh event loop."""
    return asyncio.run(supervisor.run())


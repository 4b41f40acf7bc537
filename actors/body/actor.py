"""The body actor: publishes sensor frames, applies wheel commands. Same keys for every kind.

Lockstep (simulated bodies, default; the protocol of actors.body.lockstep): publish frame k,
advance one control period with the answer to frame k - 1 while the controller computes its
answer to frame k, wait for that answer, publish frame k + 1 — deterministic, and the exchange
over Zenoh hides behind the physics. Until the answer comes the body sleeps (woken every
``WAKE_S`` to re-publish frame k every ``REPUBLISH_S``, so that a controller that starts later
still gets it). Real time: advance at the wall-clock rate with the latest command, and stop the
wheels when no command arrived for ``COMMAND_TIMEOUT_S``; each frame names the command the wheels
follow from it on (``Frame.acting_seq``: the controller's measure of the link's lag).

Ground truth goes out in batches (``TruthBatch``): in lockstep every ``TRUTH_BATCH_S`` of wall
time, and when the answer is ``WAKE_S`` late (the controller has stopped, or is slow), so the
agent holds every pose up to the result; in real time each frame's truth at once.
"""

from __future__ import annotations

import asyncio
import logging
import math
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from bridge.actor import Actor
from bridge.dispatch import Rejected
from bridge.keys import Topics
from bridge.poll import Poll
from bridge.publisher import Publisher
from bridge.messages import NO_COMMAND, Frame, Message, NewRun, Truth, TruthBatch, WheelCommand
from actors.body.lockstep import DelayedWheels, frame_of
from actors.body.registry import BodyCore

M = TypeVar("M", bound=Message)

REPUBLISH_S = 0.1
WAKE_S = 0.05
"""While the answer is late, the lockstep body's wait is woken this often, to re-publish and flush."""
TRUTH_BATCH_S = 0.05
"""In lockstep, the truths of the frames of this much wall time go out as one message."""
COMMAND_TIMEOUT_S = 0.3
MAX_WHEEL_RAD_S = 30.0
"""A wheel command beyond this (the controller asks at most ~12.5 rad/s) is refused, not applied."""


def refusing(handler: Callable[[M], None], *, log: logging.Logger) -> Callable[[M], None]:
    """handler, with any exception it raises turned into ``Rejected``: the runtime counts the
    sample as dropped and logs it rate-limited, and the thread that took it goes on (the
    traceback of the first failure goes to the debug log)."""
    first = True

    def guarded(msg: M) -> None:
        nonlocal first
        try:
            handler(msg)
        except Rejected:
            raise
        except Exception as exc:
            if first:
                first = False
                log.debug("a wheel command handler failed", exc_info=True)
            raise Rejected(f"handler failed: {type(exc).__name__}: {exc}") from None

    return guarded


class TruthBatcher:
    """Collects each frame's truth and publishes what it holds every ``period_s`` (or when told)."""

    def __init__(self, *, publisher: Publisher[TruthBatch], period_s: float, run: int = 0) -> None:
        self._pub = publisher
        self._run = run
        self._period_s = period_s
        self._pending: list[Truth] = []
        self._sent_at = time.monotonic()

    def add(self, truth: Truth | None) -> None:
        """Keep a frame's truth (None: a body without ground truth); publish if it is time."""
        if truth is not None:
            self._pending.append(truth)
            if time.monotonic() - self._sent_at >= self._period_s:
                self.flush()

    def flush(self) -> None:
        """Publish the truths held, if any."""
        if self._pending:
            self._pub.put(TruthBatch(truths=self._pending, run=self._run))
            self._pending = []
        self._sent_at = time.monotonic()


class BodyActor(Actor):
    """Runs a body core (simulation or hardware) on the robot's frame/wheels keys."""

    name = "body"

    def __init__(self, *, make_core: Callable[[], BodyCore], kind: str, lockstep: bool = True,
                 remake: Callable[[NewRun], BodyCore] | None = None, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.make_core = make_core
        self.remake = remake
        """The core of a NewRun's world (lockstep bodies; None: NewRun is not taken)."""
        self.run_number = 0
        """The run of a warm robot the frames belong to (NewRun.run)."""
        self._next_run: NewRun | None = None
        self.kind = kind
        self.lockstep = lockstep
        self.core: BodyCore | None = None
        self._command: WheelCommand | None = None
        self._command_at = 0.0
        self._waiting_seq = -1
        self._waiting = False
        """The lockstep thread is waiting for the answer to its frame."""
        self._halt = threading.Event()

    def info(self) -> dict[str, Any]:
        return {**super().info(), "kind": self.kind, "lockstep": self.lockstep}

    def _on_command(self, cmd: WheelCommand) -> None:
        """On Zenoh's thread: keep the command; in lockstep, only the answer to our frame."""
        for name in ("left_rad_s", "right_rad_s"):
            value = getattr(cmd, name)
            if not (math.isfinite(value) and abs(value) <= MAX_WHEEL_RAD_S):
                raise Rejected(f"out of range {name}: {value!r} (|speed| <= {MAX_WHEEL_RAD_S:g} rad/s)")
        if self.lockstep and cmd.seq != self._waiting_seq:
            return  # an answer to an older frame (a re-published one)
        self._command = cmd
        self._command_at = time.monotonic()

    def _answer(self, seq: int) -> WheelCommand | None:
        """In lockstep, the answer to frame seq once it has come (only the lockstep thread sets it)."""
        cmd = self._command
        return cmd if cmd is not None and cmd.seq == seq else None

    def _frame(self, seq: int, *, acting_seq: int | None = None) -> Frame:
        assert self.core is not None
        frame = frame_of(self.core, seq, run=self.run_number, acting_seq=acting_seq)
        self.robot_time_s = frame.t_s
        return frame

    def _truth(self, seq: int) -> Truth | None:
        assert self.core is not None
        truth = self.core.truth()
        if truth is None:
            return None
        return Truth(seq=seq, t_s=self.core.time_s, x_m=truth.x_m, y_m=truth.y_m, yaw_deg=truth.yaw_deg,
                     distance_m=truth.distance_m, contacts=truth.contacts, in_contact=truth.in_contact)

    async def main(self) -> int:
        # In a thread: building a large physics world must not stall the heartbeat.
        self.core = await asyncio.to_thread(self.make_core)
        self.log.info("body %s ready (%s)", self.kind, "lockstep" if self.lockstep else "real time")
        frames = self.topic_publisher(Topics.FRAME)
        truths = self.topic_publisher(Topics.TRUTH, block=True)  # each pose is sent once
        if self.lockstep:
            # The lockstep loop runs on its own thread and takes the wheel commands from a Zenoh
            # channel itself: no event-loop hop, no thread switch on the hot path. The event
            # loop keeps the heartbeat and the rest.
            commands = self.poll_topic(Topics.WHEELS, refusing(self._on_command, log=self.log))
            while True:
                batcher = TruthBatcher(publisher=truths, period_s=TRUTH_BATCH_S, run=self.run_number)
                worker = threading.Thread(target=self._lockstep, args=(frames, batcher, commands), name="lockstep")
                worker.start()
                try:
                    while worker.is_alive() and not self.stop_requested.is_set():
                        await asyncio.sleep(WAKE_S)
                        if self._waiting:
                            commands.wake()
                finally:
                    self._halt.set()
                    commands.wake()
                    await asyncio.to_thread(worker.join)
                new_run, self._next_run = self._next_run, None
                if new_run is None or self.stop_requested.is_set():
                    break
                await self._load(new_run)
                if self.core is None:
                    break
        else:
            self.subscribe_topic(Topics.WHEELS, refusing(self._on_command, log=self.log), in_thread=True)
            await self._realtime(frames, TruthBatcher(publisher=truths, period_s=0.0))
        return 0

    def declare(self) -> None:
        # Before the token: a warm robot sends its first NewRun once it sees the body alive.
        if self.remake is not None and self.lockstep:
            self.subscribe_topic(Topics.RUN, self._on_new_run)

    def _on_new_run(self, msg: NewRun) -> None:
        """A warm robot's next run: the lockstep loop ends, and starts again in its world."""
        if msg.run > self.run_number:
            self._next_run = msg
            self._halt.set()

    async def _load(self, msg: NewRun) -> None:
        """The world of a NewRun replaces the current one; its frames start again at seq 0."""
        assert self.remake is not None
        old, self.core = self.core, None
        if old is not None:
            old.close()
        try:
            self.core = await asyncio.to_thread(self.remake, msg)
        except (ValueError, OSError, RuntimeError) as exc:
            self.log.error("cannot load the world of run %d (%s): %s", msg.run, msg.maze_file, exc)
            self.request_stop()
            return
        self.run_number = msg.run
        self._command = None
        self._waiting_seq = -1
        self._halt.clear()
        if self._next_run is not None:  # another came meanwhile: it wins
            self._halt.set()
        self.log.info("run %d: world %s loaded", msg.run, Path(msg.maze_file).name)

    def _lockstep(self, frames: Publisher[Frame], truths: TruthBatcher, commands: Poll[WheelCommand]) -> None:
        """Frame k out, the physics of period k, then the answer to frame k (drained: it has
        usually arrived during the physics, and taking it costs no thread switch; else slept for)."""
        assert self.core is not None
        wheels = DelayedWheels(core=self.core)
        seq = 0
        try:
            while not self._halt.is_set():
                frame = self._frame(seq)
                self._waiting_seq = seq
                frames.put(frame)
                truths.add(self._truth(seq))
                wheels.advance()  # the physics of period seq, while the controller thinks
                self._take(commands.drain)
                republish_at = time.monotonic() + REPUBLISH_S
                while (cmd := self._answer(seq)) is None:
                    self._waiting = True
                    if not self._take(commands.wait):
                        self._halt.wait(WAKE_S)  # no hot loop if taking keeps failing
                    self._waiting = False
                    if self._halt.is_set():
                        return
                    if self._answer(seq) is None:  # woken while the answer is late
                        truths.flush()  # the poses so far go out now
                        if time.monotonic() >= republish_at:
                            republish_at += REPUBLISH_S
                            frames.put(frame)
                wheels.answer((cmd.left_rad_s, cmd.right_rad_s))
                seq += 1
        finally:
            self._waiting = False
            truths.flush()

    def _take(self, take: Callable[[], None]) -> bool:
        """Run commands.drain or commands.wait; False if it raised. Decoding and the handler
        never raise (they count a bad sample as dropped), so this only keeps the lockstep
        thread, and the run, alive through a fault in the runtime itself, logged rate-limited."""
        try:
            take()
        except Exception as exc:
            self.rejects.reject(self.keys.topic(Topics.WHEELS), f"taking commands failed: {type(exc).__name__}: {exc}")
            return False
        return True

    async def _realtime(self, frames: Publisher[Frame], truths: TruthBatcher) -> None:
        assert self.core is not None
        period = self.core.dt_s
        seq = 0
        next_tick = time.monotonic()
        while not self.stop_requested.is_set():
            # The command is chosen first: the frame says which one the wheels follow from it on.
            cmd = self._command
            if cmd is not None and time.monotonic() - self._command_at > COMMAND_TIMEOUT_S:
                self.log.warning("no wheel command for %.1f s: wheels stopped", COMMAND_TIMEOUT_S)
                self._command = cmd = None
            frames.put(self._frame(seq, acting_seq=NO_COMMAND if cmd is None else cmd.seq))
            truths.add(self._truth(seq))
            self.core.apply(cmd.left_rad_s if cmd else 0.0, cmd.right_rad_s if cmd else 0.0)
            seq += 1
            next_tick += period
            await asyncio.sleep(max(0.0, next_tick - time.monotonic()))

    async def on_stop(self) -> None:
        if self.core is not None:
            try:
                self.core.apply(0.0, 0.0)
            finally:
                self.core.close()
                self.core = None

"""The body actor: publishes sensor frames, applies wheel commands. Same keys for every kind.

Lockstep (simulated bodies, default): publish frame k, wait for the command answering frame k,
advance one control period, publish frame k+1 — deterministic and as fast as the controller.
Until the answer comes, frame k is re-published every ``REPUBLISH_S`` (so a controller that
starts later still gets it). Real time: advance at the wall-clock rate with the latest command,
and stop the wheels when no command arrived for ``COMMAND_TIMEOUT_S``.
"""

from __future__ import annotations

import asyncio
import math
import threading
import time
from collections.abc import Callable
from typing import Any

from bridge.actor import Actor, Rejected
from bridge.messages import Frame, Truth, WheelCommand
from actors.body.lockstep import frame_of
from actors.body.registry import BodyCore

REPUBLISH_S = 0.1
COMMAND_TIMEOUT_S = 0.3
MAX_WHEEL_RAD_S = 30.0
"""A wheel command beyond this (the controller asks at most ~12.5 rad/s) is refused, not applied."""


class BodyActor(Actor):
    """Runs a body core (simulation or hardware) on the robot's frame/wheels keys."""

    name = "body"

    def __init__(self, *, make_core: Callable[[], BodyCore], kind: str, lockstep: bool = True, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.make_core = make_core
        self.kind = kind
        self.lockstep = lockstep
        self.core: BodyCore | None = None
        self._command: WheelCommand | None = None
        self._command_at = 0.0
        self._answered = threading.Event()
        self._waiting_seq = -1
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
        self._answered.set()

    def _frame(self, seq: int) -> Frame:
        assert self.core is not None
        return frame_of(self.core, seq)

    def _truth(self, seq: int) -> Truth | None:
        assert self.core is not None
        truth = self.core.truth()
        if truth is None:
            return None
        x, y, yaw, dist, contacts, in_contact = truth
        return Truth(seq=seq, t_s=self.core.time_s, x_m=x, y_m=y, yaw_deg=yaw, distance_m=dist,
                     contacts=contacts, in_contact=in_contact)

    async def main(self) -> int:
        # In a thread: building a large physics world must not stall the heartbeat.
        self.core = await asyncio.to_thread(self.make_core)
        self.log.info("body %s ready (%s)", self.kind, "lockstep" if self.lockstep else "real time")
        frames = self.topic_publisher("frame")
        truths = self.topic_publisher("truth")
        self.subscribe_topic("wheels", self._on_command, in_thread=True)
        if self.lockstep:
            # The lockstep loop runs on its own thread, woken straight from Zenoh's callback:
            # no event-loop hop on the hot path. The loop keeps the heartbeat and the rest.
            worker = threading.Thread(target=self._lockstep, args=(frames, truths), name="lockstep")
            worker.start()
            try:
                while worker.is_alive() and not self.stop_requested.is_set():
                    await asyncio.sleep(0.05)
            finally:
                self._halt.set()
                await asyncio.to_thread(worker.join)
        else:
            await self._realtime(frames, truths)
        return 0

    def _lockstep(self, frames: Any, truths: Any) -> None:
        assert self.core is not None
        seq = 0
        while not self._halt.is_set():
            frame = self._frame(seq)
            truth = self._truth(seq)
            self._waiting_seq = seq
            self._answered.clear()
            while not self._halt.is_set():
                frames.put(frame)
                if truth is not None:
                    truths.put(truth)
                if self._answered.wait(REPUBLISH_S):
                    break
            else:
                return
            cmd = self._command
            assert cmd is not None
            self.core.apply(cmd.left_rad_s, cmd.right_rad_s)
            seq += 1

    async def _realtime(self, frames: Any, truths: Any) -> None:
        assert self.core is not None
        period = self.core.dt_s
        seq = 0
        next_tick = time.monotonic()
        while not self.stop_requested.is_set():
            frames.put(self._frame(seq))
            truth = self._truth(seq)
            if truth is not None:
                truths.put(truth)
            cmd = self._command
            fresh = cmd is not None and time.monotonic() - self._command_at <= COMMAND_TIMEOUT_S
            if cmd is not None and not fresh:
                self.log.warning("no wheel command for %.1f s: wheels stopped", COMMAND_TIMEOUT_S)
                self._command = None
            self.core.apply(cmd.left_rad_s if fresh and cmd else 0.0, cmd.right_rad_s if fresh and cmd else 0.0)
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

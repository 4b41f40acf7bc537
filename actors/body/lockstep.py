"""The lockstep protocol between a simulated body and a controller, and its in-process form.

Frame k is sensed at the start of control period k; the wheel command answering it acts from the
start of period k + 1 (one period of actuation latency, as on a real car, where sensing,
thinking and the PWM write all take time). During period k the body applies the answer to
frame k - 1 — which is what lets the body actor step the physics while the controller, in
another process, computes its answer: the exchange costs no wall time next to the physics.

``DelayedWheels`` is that one rule; the body actor, ``run_lockstep`` and every in-process loop
(tests, benchmarks, tools) use it, so that a run over Zenoh and the same run in one process are
the same run, bit for bit.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

from bridge.messages import Frame, RunResult
from actors.body.registry import BodyCore
from world.robot_model import Wheels

class Stepped(Protocol):
    """What ``run_lockstep`` drives: a controller fed one frame per tick."""

    @property
    def finished(self) -> bool: ...

    @property
    def result(self) -> RunResult | None: ...

    def step(self, frame: Frame) -> Wheels: ...

    def drain_events(self) -> list[Any]: ...


def frame_of(core: BodyCore, seq: int, *, run: int = 0, acting_seq: int | None = None) -> Frame:
    """The sensor frame a body core gives now, numbered seq, of a warm robot's run (acting_seq:
    Frame.acting_seq, a real-time body's)."""
    reading = core.sense()
    return Frame(seq=seq, t_s=core.time_s, front_m=reading.front_m, left_m=reading.left_m, right_m=reading.right_m,
                 yaw_deg=reading.yaw_deg, gate=reading.gate, run=run, acting_seq=acting_seq)


class DelayedWheels:
    """The actuation latency of the lockstep protocol: holds each answer for one control period."""

    def __init__(self, *, core: BodyCore) -> None:
        self.core = core
        self.acting: Wheels = (0.0, 0.0)
        """The command acting during the current period (the answer to the previous frame)."""

    def advance(self) -> None:
        """Step the core one control period with the acting command."""
        self.core.apply(*self.acting)

    def answer(self, wheels: Wheels) -> None:
        """The answer to the current frame: it acts from the next period on."""
        self.acting = (float(wheels[0]), float(wheels[1]))

    def step(self, wheels: Wheels) -> None:
        """In process: advance one period, then take the answer to the frame sensed before it."""
        self.advance()
        self.answer(wheels)


def run_lockstep(core: BodyCore, controller: Stepped, *, on_events: Callable[[list[Any]], None] | None = None,
                 max_steps: int | None = None) -> RunResult | None:
    """Step controller and core until the run ends (or max_steps); returns the controller's result.

    on_events receives the Decision/TreeSnapshot messages drained after each step.
    """
    wheels = DelayedWheels(core=core)
    seq = 0
    while not controller.finished and (max_steps is None or seq < max_steps):
        wheels.step(controller.step(frame_of(core, seq)))
        events = controller.drain_events()
        if on_events is not None:
            on_events(events)
        seq += 1
    result: RunResult | None = controller.result
    return result

"""A body core and a controller in one process, in lockstep: the loop without Zenoh.

The same frame/command exchange the body and controller actors make over Zenoh, for tests,
benchmarks and tools that want the algorithm's decisions without processes.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from bridge.messages import Frame, RunResult
from actors.body.registry import BodyCore


def frame_of(core: BodyCore, seq: int) -> Frame:
    """The sensor frame a body core gives now, numbered seq."""
    front, left, right, yaw, gate = core.sense()
    return Frame(seq=seq, t_s=core.time_s, front_m=front, left_m=left, right_m=right, yaw_deg=yaw, gate=gate)


def run_lockstep(core: BodyCore, controller: Any, *, on_events: Callable[[list[Any]], None] | None = None,
                 max_steps: int | None = None) -> RunResult | None:
    """Step controller and core until the run ends (or max_steps); returns the controller's result.

    on_events receives the Decision/TreeSnapshot messages drained after each step.
    """
    seq = 0
    while not controller.finished and (max_steps is None or seq < max_steps):
        core.apply(*controller.step(frame_of(core, seq)))
        events = controller.drain_events()
        if on_events is not None:
            on_events(events)
        seq += 1
    return controller.result

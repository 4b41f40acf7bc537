"""The controller actor: runs the report's Sense-Think-Act on every frame of the body.

It waits for the agent's Start (which carries the configuration and names the strategy: the
report's tree search, or a cell-map strategy), then answers each frame with a wheel command,
publishing the Decision, the tree and the cell map when they change. A frame
seen twice (the body re-publishes while waiting) is answered with the same command. When the
run ends it publishes the RunResult and stops answering. Frames are handled on Zenoh's thread
(the lockstep hot path); agent commands on the event loop; a lock keeps them apart.
"""

from __future__ import annotations

import threading
from typing import Any

from bridge.actor import Actor, Rejected
from bridge.messages import (
    Abort, CellMapSnapshot, Configure, Decision, Frame, RunResult, Start, TreeSnapshot, WheelCommand,
)
from actors.controller.cell_controller import CellController
from actors.controller.core import Controller
from actors.controller.guard import frame_fault


class ControllerActor(Actor):
    """Hosts one Controller per run on the robot's keys."""

    name = "controller"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.controller: Controller | CellController | None = None
        self.run_id: str | None = None
        self._last: WheelCommand | None = None
        self._unanswered: Frame | None = None
        """The newest frame seen before a run started: Start answers it at once."""
        self._run = 0
        """The run (Frame.run) whose frames the running controller answers."""
        self._decided: tuple[Any, ...] | None = None
        """What the last published decision said (all but its seq and time)."""
        self._lock = threading.Lock()

    def info(self) -> dict[str, Any]:
        return {**super().info(), "run_id": self.run_id}

    async def main(self) -> int:
        self._wheels = self.topic_publisher("wheels")
        self._decisions = self.topic_publisher("decision", block=True)  # a change is sent once
        self._trees = self.topic_publisher("tree", block=True)
        self._maps = self.topic_publisher("map", block=True)
        self._publishers = {Decision: self._decisions, TreeSnapshot: self._trees, CellMapSnapshot: self._maps}
        self._results = self.topic_publisher("result", block=True)
        # Frames first: by the time the agent sees the control subscription (and sends Start),
        # the body has most likely seen the frame subscription (else its next re-publication).
        self.subscribe_topic("frame", self._on_frame, in_thread=True)
        self.subscribe_topic("control", self._on_control)
        await self.stop_requested.wait()
        return 0

    def _on_control(self, cmd: Start | Configure | Abort) -> None:
        with self._lock:
            self._control(cmd)

    def _control(self, cmd: Start | Configure | Abort) -> None:
        if isinstance(cmd, Start):
            if cmd.run_id == self.run_id:
                return  # the agent repeats Start until it sees us answer
            try:
                kind = Controller if cmd.config.strategy == "tree" else CellController
                self.controller = kind(config=cmd.config)
            except ValueError as exc:
                self.log.error("cannot start run %s: %s", cmd.run_id, exc)
                self._results.put(RunResult(
                    solved=False, failure=str(exc), t_s=0.0, number_of_nodes=0, number_of_dead_end=0,
                    tree_dict={}, trajectory=[], performed_com_actions=[], rotations=0, balance_events=0, cycles=0,
                ))
                return
            self.run_id = cmd.run_id
            self._last = None
            self._decided = None
            self.log.info("run %s started", cmd.run_id)
            self._run = cmd.run
            waiting, self._unanswered = self._unanswered, None
            if waiting is not None and waiting.run == cmd.run:  # the body is waiting on it: no need to wait for its re-publication
                with self.logs_after():
                    self._frame(waiting, refused=frame_fault(waiting) is not None)
        elif self.controller is None:
            self.log.warning("%s ignored: no run started", type(cmd).__name__)
        elif isinstance(cmd, Configure):
            try:
                self.controller.configure(cmd.config)
            except ValueError as exc:
                self.log.error("configuration refused, keeping the running one: %s", exc)
                return
            self.log.info("configuration updated")
        else:
            self.controller.abort(cmd.reason)

    def _on_frame(self, frame: Frame) -> None:
        fault = frame_fault(frame)
        with self._lock, self.logs_after():  # the answer first: the body waits on it
            self._frame(frame, refused=fault is not None)
        if fault is not None:
            raise Rejected(fault)  # not answered; counted and logged (rate limited) by the runtime

    def _frame(self, frame: Frame, *, refused: bool = False) -> None:
        ctl = self.controller
        if ctl is None or frame.run != self._run:  # no run yet, or a frame of another world
            self._unanswered = frame
            return
        if self._last is not None and frame.seq == self._last.seq:
            self._wheels.put(self._last)
            return
        if ctl.finished:
            return
        left, right = ctl.step(frame)  # an impossible frame: every controller counts it, never acts on it
        if refused and not ctl.finished:
            return
        self._last = WheelCommand(seq=frame.seq, left_rad_s=left, right_rad_s=right)
        self._wheels.put(self._last)
        for event in ctl.drain_events():
            if not isinstance(event, Decision) or self._is_new(event):
                self._publishers[type(event)].put(event)
        if ctl.finished and ctl.result is not None:
            self._results.put(ctl.result)
            self.log.info("run %s finished: %s", self.run_id, "solved" if ctl.result.solved else ctl.result.failure)

    def _is_new(self, decision: Decision) -> bool:
        """Whether a decision differs from the last one published (seq, time and cycle aside)."""
        said = (decision.mode, decision.state, decision.position, decision.candidates, decision.chosen, decision.node)
        if said == self._decided:
            return False
        self._decided = said
        return True

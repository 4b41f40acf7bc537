"""The controller actor: runs the report's Sense-Think-Act on every frame of the body.

It waits for the agent's Start (which carries the configuration and names the strategy: the
report's tree search, or a cell-map strategy), then answers each frame with a wheel command,
publishing the Decision, the tree and the cell map when they change. Every frame meets the
gate first (``ControllerBase.refuse``; ``frame_fault`` before a run): an impossible frame is
rejected (counted and logged by the runtime) and never handled, neither kept nor answered. A frame
seen twice (the body re-publishes while waiting) is answered with the same command. When the
run ends it publishes the RunResult and stops answering. Frames are handled on Zenoh's thread
(the lockstep hot path); agent commands on the event loop; a lock keeps them apart.
"""

from __future__ import annotations

import threading
from typing import Any

from bridge.actor import Actor
from bridge.dispatch import Rejected
from bridge.keys import Topics
from bridge.publisher import Publisher
from bridge.messages import (
    Abort, CellMapSnapshot, Configure, Decision, Frame, RunResult, Start, TreeSnapshot, WheelCommand,
)
from actors.controller.guard import frame_fault
from actors.controller.motion import STOP
from world.robot_model import Wheels
from actors.controller.strategies import RunController, make_controller, strategy_class


class ControllerActor(Actor):
    """Hosts one Controller per run on the robot's keys."""

    name = "controller"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.controller: RunController | None = None
        self.run_id: str | None = None
        self._last: WheelCommand | None = None
        self._unanswered: Frame | None = None
        """The newest frame seen before a run started, if the gate admitted it: Start answers it
        at once."""
        self._run = 0
        """The run (Frame.run) whose frames the running controller answers."""
        self._decided: tuple[Any, ...] | None = None
        """What the last published decision said (all but its seq and time)."""
        self._lock = threading.Lock()

    def info(self) -> dict[str, Any]:
        return {**super().info(), "run_id": self.run_id}

    async def main(self) -> int:
        self._wheels = self.topic_publisher(Topics.WHEELS)
        self._decisions = self.topic_publisher(Topics.DECISION, block=True)  # a change is sent once
        self._trees = self.topic_publisher(Topics.TREE, block=True)
        self._maps = self.topic_publisher(Topics.MAP, block=True)
        self._publishers: dict[type, Publisher[Any]] = {Decision: self._decisions, TreeSnapshot: self._trees,
                                                        CellMapSnapshot: self._maps}
        self._results = self.topic_publisher(Topics.RESULT, block=True)
        # Frames first: by the time the agent sees the control subscription (and sends Start),
        # the body has most likely seen the frame subscription (else its next re-publication).
        self.subscribe_topic(Topics.FRAME, self._on_frame, in_thread=True)
        self.subscribe_topic(Topics.CONTROL, self._on_control)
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
                self.controller = make_controller(cmd.config)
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
                    self._frame(waiting)
        elif self.controller is None:
            self.log.warning("%s ignored: no run started", type(cmd).__name__)
        elif isinstance(cmd, Configure):
            try:
                strategy_class(cmd.config.strategy)  # an unregistered name is refused, as at Start
                self.controller.configure(cmd.config)
            except ValueError as exc:
                self.log.error("configuration refused, keeping the running one: %s", exc)
                return
            self.log.info("configuration updated")
        else:
            self.controller.abort(cmd.reason)

    def _on_frame(self, frame: Frame) -> None:
        self.robot_time_s = frame.t_s
        with self._lock, self.logs_after():  # the answer first: the body waits on it
            fault = self._gate(frame)
            if fault is None:
                self._frame(frame)
        if fault is not None:
            raise Rejected(fault)  # counted and logged (rate limited) by the runtime

    def _gate(self, frame: Frame) -> str | None:
        """Why a frame must not be handled, or None. The run's controller counts an impossible
        frame; when it was the one that ended the run, the wheels go off and the result out."""
        ctl = self.controller
        if ctl is None or frame.run != self._run:  # no run yet, or a frame of another world
            fault = frame_fault(frame)
            if fault is not None:
                self._unanswered = None  # the body waits on this one: an older frame is no answer
            return fault
        running = not ctl.finished
        fault = ctl.refuse(frame)
        if fault is not None and running and ctl.finished:
            self._answer(frame, STOP)
        return fault

    def _frame(self, frame: Frame) -> None:
        """An admitted frame: kept until a run starts, answered while one runs, a re-published
        one with the same command."""
        ctl = self.controller
        if ctl is None or frame.run != self._run:  # no run yet, or a frame of another world
            self._unanswered = frame
            return
        if self._last is not None and frame.seq == self._last.seq:
            self._wheels.put(self._last)
            return
        if not ctl.finished:
            self._answer(frame, ctl.tick(frame))

    def _answer(self, frame: Frame, wheels: Wheels) -> None:
        """Publish the answer to frame and what the run queued; the result once it ended."""
        ctl = self.controller
        assert ctl is not None
        self._last = WheelCommand(seq=frame.seq, left_rad_s=wheels[0], right_rad_s=wheels[1])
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

"""What stands between a body's frame and a controller's algorithm, for every controller kind.

``FrameScreen.step`` is the controller interface's tick: an impossible frame is refused
(``ImpossibleFrames``), the sensors are checked against the motion acting on them
(``SensorGuard``), and the algorithm gets the frame predicted for when its answer starts to act
(``LatencyPredictor``). The tree Controller and the CellController inherit it and implement
``_step`` (the algorithm's tick) and ``_fail`` (end the run as a failure).
"""

from __future__ import annotations

import logging

from actors.body.robot_model import RobotModel
from actors.controller.enums import ControllerFailure
from actors.controller.guard import ImpossibleFrames, SensorGuard
from actors.controller.latency import LatencyPredictor
from actors.controller.motion import STOP, Wheels
from bridge.messages import Frame, RunResult

log = logging.getLogger("controller")

MAX_BAD_FRAMES = 20
"""Impossible frames in a row that end a run as a sensor fault (one second at 20 Hz)."""


class FrameScreen:
    """The frame screening and the latency prediction of a controller (a base class)."""

    result: RunResult | None

    def __init__(self, *, model: RobotModel, pitch_m: float) -> None:
        self.result = None
        self.guard = SensorGuard(model=model, pitch_m=pitch_m)
        self.impossible = ImpossibleFrames(limit=MAX_BAD_FRAMES)
        self.latency = LatencyPredictor(model=model)

    @property
    def finished(self) -> bool:
        return self.result is not None

    @property
    def bad_frames(self) -> int:
        """Impossible frames in a row (frame_fault), answered with the wheels off."""
        return self.impossible.in_a_row

    def step(self, frame: Frame) -> Wheels:
        """One control tick: the wheel speeds (left, right rad/s) answering this frame.

        The algorithm sees the frame predicted for when the answer starts to act (one period of
        actuation latency, actors.controller.latency). An impossible frame never reaches it: it
        is answered with the wheels off, and MAX_BAD_FRAMES of them in a row end the run as a
        sensor fault.
        """
        wheels = self._answer(frame)
        self.latency.answered(wheels)
        return wheels

    def _answer(self, frame: Frame) -> Wheels:
        if self.result is not None:
            return STOP
        try:
            fault = self.impossible.refuse(frame)
        except ControllerFailure as exc:
            return self._fail(str(exc), self.impossible.end_frame(frame))
        if fault is not None:
            log.debug("frame %d refused: %s", frame.seq, fault)
            return STOP
        try:
            checked = self.guard.check(frame)  # the sensors against the motion acting on them
        except ControllerFailure as exc:
            return self._fail(str(exc), frame)
        wheels = self._step(self.latency.predict(checked))
        self.guard.commanded(self.latency.acting)
        return wheels

    def _step(self, frame: Frame) -> Wheels:
        """The algorithm's tick on a screened, predicted frame."""
        raise NotImplementedError

    def _fail(self, reason: str, frame: Frame) -> Wheels:
        """End the run as a failure with this reason, at this frame; the wheels off."""
        raise NotImplementedError

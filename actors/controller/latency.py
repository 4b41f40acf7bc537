"""The actuation latency every body has, and the controller's prediction across it.

The wheel command answering frame k acts from the start of period k + 1 (actors.body.lockstep;
a real car in real time is the same: it applies the newest command at its next tick). During
period k the robot still moves with the answer to frame k - 1. ``LatencyPredictor`` turns frame
k into the frame expected one period later, when the answer starts to act, from the command
acting meanwhile (a Smith predictor): the algorithm then reasons as if its commands acted at
once, and a spin stops on target instead of one period past it.
"""

from __future__ import annotations

import math

import msgspec

from world.robot_model import RobotModel, Wheels
from bridge.messages import Frame


class LatencyPredictor:
    """Frames as they will be when the next command starts to act."""

    def __init__(self, *, model: RobotModel) -> None:
        self.model = model
        self.acting: Wheels = (0.0, 0.0)
        """The command acting during the current period: the answer to the previous frame."""

    def predict(self, frame: Frame) -> Frame:
        """Frame one control period later: the yaw turned and the front wall approached by the
        acting command's twist; the sides and the gate as read (no model can foresee an
        opening). The time stamp stays the frame's own: what integrates commands over robot time
        (odometry, the loop detector) is ahead by the acting command already."""
        speed_m_s, yaw_rate_rad_s = self.model.body_twist(*self.acting)
        period_s = self.model.control_period_s
        front_m = frame.front_m
        if front_m is not None:
            front_m = max(0.0, front_m - speed_m_s * period_s)
        return msgspec.structs.replace(
            frame, front_m=front_m,
            yaw_deg=(frame.yaw_deg + math.degrees(yaw_rate_rad_s * period_s)) % 360.0)

    def answered(self, wheels: Wheels) -> None:
        """The answer to the frame just predicted: it acts during the next period."""
        self.acting = wheels

"""The actuation latency every body has, and the controller's prediction across it.

The wheel command answering frame k acts from the start of period k + 1 (actors.body.lockstep;
a real car in real time is the same: it applies the newest command at its next tick). During
period k the robot still moves with the answer to frame k - 1. ``LatencyPredictor`` turns frame
k into the frame expected one period later, when the answer starts to act, from the command
acting meanwhile (a Smith predictor): the algorithm then reasons as if its commands acted at
once, and a spin stops on target instead of one period past it.

Over a slow link (a car on Wi-Fi) more answers are on their way when a frame is taken. A
real-time body says which answer its wheels follow (``Frame.acting_seq``); how many answers were
on their way, frame after frame, gives the link's lag in periods (``lag_frames``: the median of
the last LAG_WINDOW frames, so that a retransmission holding the commands up now and then does
not count, as the body then skips the answers that come together), and the prediction runs over
that many of the newest answers too, each acting for a period before the answer to frame k. A
lockstep frame says nothing and has no lag.
"""

from __future__ import annotations

import math
from collections import deque

import msgspec

from world.robot_model import RobotModel, Wheels
from bridge.messages import NO_COMMAND, Frame

STOPPED: Wheels = (0.0, 0.0)
MAX_LAG_FRAMES = 20
"""The largest lag counted (one second at 20 Hz); older answers are forgotten."""
LAG_WINDOW = 20
"""The frames whose lag the estimate is the median of."""


class LatencyPredictor:
    """Frames as they will be when the next command starts to act."""

    def __init__(self, *, model: RobotModel) -> None:
        self.model = model
        self.acting: Wheels = STOPPED
        """The command acting during the current period: in lockstep the answer to the previous
        frame (so, once ``answered``, that answer); from a real-time body the one its frame named."""
        self._answers: dict[int, Wheels] = {}
        """The recent answers, by the seq of the frame they answered."""
        self._lags: deque[int] = deque(maxlen=LAG_WINDOW)

    @property
    def lag_frames(self) -> int:
        """How many answers are on their way to the body when it takes a frame, as the recent
        frames said (0 in lockstep)."""
        return sorted(self._lags)[(len(self._lags) - 1) // 2] if self._lags else 0

    def predict(self, frame: Frame) -> Frame:
        """Frame as it will be when its answer acts: the yaw turned and the front wall approached
        by the twist of the command acting, then of each answer on its way, a period each; the
        sides and the gate as read (no model can foresee an opening). The time stamp stays the
        frame's own: what integrates commands over robot time (odometry, the loop detector) is
        ahead by the acting command already."""
        pending: list[Wheels] = []
        acting_seq = frame.acting_seq
        if acting_seq is not None:
            self.acting = self._answers.get(acting_seq, STOPPED)
            if acting_seq != NO_COMMAND:
                self._lags.append(max(0, min(MAX_LAG_FRAMES, frame.seq - 1 - acting_seq)))
            first = max(acting_seq + 1, frame.seq - self.lag_frames)
            pending = [self._answers.get(seq, STOPPED) for seq in range(first, frame.seq)]
        period_s = self.model.control_period_s
        ahead_m = turned_rad = 0.0
        for wheels in (self.acting, *pending):
            speed_m_s, yaw_rate_rad_s = self.model.body_twist(*wheels)
            ahead_m += speed_m_s * period_s
            turned_rad += yaw_rate_rad_s * period_s
        front_m = frame.front_m
        if front_m is not None:
            front_m = max(0.0, front_m - ahead_m)
        return msgspec.structs.replace(frame, front_m=front_m, yaw_deg=(frame.yaw_deg + math.degrees(turned_rad)) % 360.0)

    def answered(self, seq: int, wheels: Wheels) -> None:
        """The answer to frame seq, just predicted: it acts once the body has it."""
        self.acting = wheels
        self._answers[seq] = wheels
        if len(self._answers) > 2 * MAX_LAG_FRAMES:
            self._answers = {k: v for k, v in self._answers.items() if k >= seq - MAX_LAG_FRAMES}

"""The heading corrected from the side walls: a gyro's yaw wanders, the maze's walls do not.

An MPU6050 keeps a bias after its start-up calibration, and the bias drifts, so the yaw it
integrates wanders by degrees over a run. A robot holding that yaw drives slanted: it drifts
toward a wall where only one side is seen, and its side rays read openings late or early. The
walls tell the true heading: driving along a straight side wall, the side distance changes by
sin(true heading) per metre travelled, while the gyro says how the heading turned. So along
every straight stretch of side wall, z = (integral of sin(yaw - compass) over the distance) -
(lateral position from the wall) grows by the yaw error per metre; a least-squares slope of z
over the distance, pooled over both sides, measures the error, and ``WallHeading`` takes it
off every later yaw, weighted by how much the stretch tells (a scalar Kalman filter whose
error grows between stretches as the bias wanders).

A stretch of one side ends where its reading stops (an opening), jumps (a post, a corner), the
robot stops or turns, or after MAX_STRETCH_M; readings near either end are left out (a wide
beam hears a wall's end before and after its sensor passes it). A reading held between two
firings lags the robot by a constant delay, which moves the points along the stretch and leaves
the slope as it is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import msgspec

from bridge.messages import Frame
from world.enums import Compass, angle_diff_deg
from world.robot_model import RobotModel, Wheels

MIN_DRIVE_M_S = 0.05
"""Slower than this (a spin, a pause) is not driving along a wall."""
MAX_REL_DEG = 20.0
"""Farther than this from a compass heading, the robot is turning, not following a wall."""
JUMP_M = 0.02
"""A side reading that changes this much from one firing to the next met another surface."""
END_TRIM_M = 0.08
"""Readings this close to either end of a stretch are left out (a beam hears a wall's end)."""
MIN_SPAN_M = 0.12
"""A stretch shorter than this (after the trim) tells too little."""
MIN_POINTS = 5
MAX_STRETCH_M = 0.9
"""A longer stretch is closed and a new one begun, so that a long corridor corrects as it goes."""
READING_SIGMA_M = 0.008
"""Spread of one side reading about the wall line (ranger noise; a held reading repeats its error
over three frames, so the spread of independent readings is inflated by about sqrt(3))."""
DRIFT_DEG2_PER_S = 0.05
"""Growth of the heading error's variance between stretches (the bias wanders and integrates)."""
START_SIGMA_DEG = 1.0
"""The heading error's spread at the start (the robot is placed by hand)."""


@dataclass
class _Stretch:
    """The readings of one side along one straight stretch: (distance along, z) per firing."""

    points: list[tuple[float, float]] = field(default_factory=list)
    last_m: float | None = None


class WallHeading:
    """Yaw corrected by the heading error measured against the side walls."""

    def __init__(self, *, model: RobotModel) -> None:
        self._model = model
        self.offset_deg = 0.0
        """What is taken off every yaw read: the gyro's error as last measured."""
        self._var_deg2 = START_SIGMA_DEG ** 2
        self._acting: Wheels = (0.0, 0.0)
        self._t_s: float | None = None
        self._compass: Compass | None = None
        self._u_m = 0.0
        """Distance along the stretch's compass heading."""
        self._sin_m = 0.0
        """Integral of sin(yaw - compass) over the distance: the lateral motion the gyro says."""
        self._sides: dict[str, _Stretch] = {"left_m": _Stretch(), "right_m": _Stretch()}

    def correct(self, frame: Frame) -> Frame:
        """The frame with its yaw corrected; the frame's sides extend the stretches."""
        yaw_deg = frame.yaw_deg - self.offset_deg
        self._observe(frame, yaw_deg)
        if self.offset_deg == 0.0:
            return frame
        return msgspec.structs.replace(frame, yaw_deg=(yaw_deg + 180.0) % 360.0 - 180.0)

    def commanded(self, acting: Wheels) -> None:
        """The command acting until the next frame (it moves the robot along the wall)."""
        self._acting = acting

    def _observe(self, frame: Frame, yaw_deg: float) -> None:
        dt_s = 0.0 if self._t_s is None else frame.t_s - self._t_s
        if self._t_s is not None:
            self._var_deg2 += DRIFT_DEG2_PER_S * dt_s
        self._t_s = frame.t_s
        speed_m_s, _ = self._model.body_twist(*self._acting)
        compass = Compass.nearest(yaw_deg)
        rel_rad = math.radians(angle_diff_deg(yaw_deg, compass.value))
        if (speed_m_s < MIN_DRIVE_M_S or abs(math.degrees(rel_rad)) > MAX_REL_DEG or compass is not self._compass
                or self._u_m > MAX_STRETCH_M):
            self._close()
            self._compass = compass
            if speed_m_s < MIN_DRIVE_M_S or abs(math.degrees(rel_rad)) > MAX_REL_DEG:
                return
        else:
            step_m = speed_m_s * dt_s
            self._u_m += step_m * math.cos(rel_rad)
            self._sin_m += step_m * math.sin(rel_rad)
        for name, sign in (("left_m", 1.0), ("right_m", -1.0)):
            side = self._sides[name]
            reading: float | None = getattr(frame, name)
            if reading is None or (side.last_m is not None and abs(reading - side.last_m) > JUMP_M):
                self._fit(side)
                side.last_m = reading
                continue
            side.points.append((self._u_m, self._sin_m + sign * reading))
            side.last_m = reading

    def _close(self) -> None:
        """End the stretch on both sides (fitting what they hold) and start a new one."""
        for side in self._sides.values():
            self._fit(side)
            side.last_m = None
        self._u_m = self._sin_m = 0.0

    def _fit(self, side: _Stretch) -> None:
        """The heading error from one side's stretch, folded into the offset; the stretch emptied."""
        points, side.points = side.points, []
        if len(points) < MIN_POINTS:
            return
        lo, hi = points[0][0] + END_TRIM_M, points[-1][0] - END_TRIM_M
        kept = [(u, z) for u, z in points if lo <= u <= hi]
        if len(kept) < MIN_POINTS or kept[-1][0] - kept[0][0] < MIN_SPAN_M:
            return
        n = len(kept)
        mean_u = sum(u for u, _ in kept) / n
        mean_z = sum(z for _, z in kept) / n
        sxx = sum((u - mean_u) ** 2 for u, _ in kept)
        sxy = sum((u - mean_u) * (z - mean_z) for u, z in kept)
        error_deg = math.degrees(math.atan(sxy / sxx))
        measured_var_deg2 = math.degrees(READING_SIGMA_M / math.sqrt(sxx)) ** 2
        gain = self._var_deg2 / (self._var_deg2 + measured_var_deg2)
        self.offset_deg += gain * error_deg
        self._var_deg2 *= 1.0 - gain

"""Sensor sanity checks between the body's frames and the controller's algorithm.

Frames are validated for types by msgspec, not for values: a faulty (or spoofed) body can send a
negative, non-finite or absurd distance, readings stuck at one value, or no reading at all (None)
for a while. ``frame_fault`` names what makes a frame impossible (the controller answers it with
the wheels off and never acts on it); ``SensorGuard`` keeps the front sensor honest:

- a wall the front sensor saw does not vanish while the robot drives toward it: when the front
  reads None right after a distance, with the heading unchanged, the wall is kept at the
  distance reckoned from the wheel commands (a dropout, or the wall under the sensor's window);
- a distance must follow the robot's motion: the front one while it drives; while it turns,
  every one, when another sensor shows the turn. A distance unchanged over ``STUCK_WINDOW_S`` of
  motion is a stuck sensor (or a robot blocked by a wall) and ends the run, so that a contact
  never lasts more than a touch (a blocked spin is Motion.rotate_to's). A sensor stuck at None
  (no reading) cannot be told from an opening.
"""

from __future__ import annotations

import math
from collections import deque

import msgspec

from actors.body.robot_model import RobotModel
from actors.controller.enums import ControllerFailure, angle_diff_deg
from bridge.messages import Frame

MAX_DISTANCE_M = 10.0
"""No proximity sensor of a body reads farther: a larger distance is a fault."""
STUCK_WINDOW_S = 0.5
STUCK_SPREAD_M = 1e-4
"""Front readings spread less than this over the window, while driving, are "unchanged"."""
MIN_DRIVE_M_S = 0.05
"""Commanded speeds under this (a spin in place, a pause) are not "driving"."""

MIN_TURN_DEG = 5.0
"""Over the window, a turn of this much changes every distance to a straight wall."""
RECKON_MAX_TURN_DEG = 10.0
"""A wall kept by reckoning is dropped once the heading turned this far from where it was seen."""


def frame_fault(frame: Frame) -> str | None:
    """Why a frame cannot be a reading of a body (one line, kind first), or None if it can."""
    for name in ("front_m", "left_m", "right_m"):
        d = getattr(frame, name)
        if d is not None and not (math.isfinite(d) and 0.0 <= d <= MAX_DISTANCE_M):
            return f"out of range {name}: {d!r} (a distance 0..{MAX_DISTANCE_M:g} m, or None)"
    if not (math.isfinite(frame.yaw_deg) and -360.0 <= frame.yaw_deg <= 360.0):
        return f"out of range yaw_deg: {frame.yaw_deg!r} (-360..360)"
    if not (math.isfinite(frame.t_s) and frame.t_s >= 0.0):
        return f"out of range t_s: {frame.t_s!r} (a robot time >= 0)"
    if frame.seq < 0:
        return f"out of range seq: {frame.seq} (>= 0)"
    return None


class SensorGuard:
    """Reckons a wall the front sensor lost and detects a front sensor stuck while driving."""

    def __init__(self, *, model: RobotModel) -> None:
        self._model = model
        self._wall: tuple[float, float] | None = None
        """(distance_m, yaw_deg) of the wall ahead, reckoned since the front last read it."""
        window = max(2, round(STUCK_WINDOW_S / model.control_period_s) + 1)
        self._recent: deque[tuple[Frame, float]] = deque(maxlen=window)
        """(frame, speed_m_s commanded after it) of the last frames."""

    def check(self, frame: Frame) -> Frame:
        """The frame the algorithm acts on; ControllerFailure if the front sensor is stuck."""
        self._check_stuck(frame)
        front = frame.front_m
        if front is not None:
            self._wall = (front, frame.yaw_deg)
            return frame
        if self._wall is None:
            return frame
        distance_m, yaw_deg = self._wall
        if abs(angle_diff_deg(frame.yaw_deg, yaw_deg)) > RECKON_MAX_TURN_DEG or distance_m > self._model.sensor_max_m:
            self._wall = None  # turned away, or backed out of the window: None means open again
            return frame
        return msgspec.structs.replace(frame, front_m=max(distance_m, 0.0))

    def commanded(self, wheels: tuple[float, float]) -> None:
        """The wheel speeds answering the last checked frame (they move the reckoned wall)."""
        speed_m_s, _ = self._model.body_twist(*wheels)
        if self._recent:
            self._recent[-1] = (self._recent[-1][0], speed_m_s)
        if self._wall is not None:
            self._wall = (self._wall[0] - speed_m_s * self._model.control_period_s, self._wall[1])

    def _check_stuck(self, frame: Frame) -> None:
        self._recent.append((frame, 0.0))
        if len(self._recent) < self._recent.maxlen:  # type: ignore[operator]
            return
        frames = [f for f, _ in self._recent]
        driving = all(abs(speed) >= MIN_DRIVE_M_S for _, speed in list(self._recent)[:-1])
        turned = max(abs(angle_diff_deg(f.yaw_deg, frames[0].yaw_deg)) for f in frames) >= MIN_TURN_DEG
        series = {name: [getattr(f, name) for f in frames] for name in ("front_m", "left_m", "right_m")}
        still = {name: None not in values and max(values) - min(values) < STUCK_SPREAD_M  # type: ignore[type-var, operator]
                 for name, values in series.items()}
        moved = {name: len(set(values)) > 1 and not still[name] for name, values in series.items()}
        for name, values in series.items():
            if not still[name]:
                continue
            if (driving and name == "front_m") or (turned and any(moved[o] for o in series if o != name)):
                raise ControllerFailure(
                    f"{name.removesuffix('_m')} sensor stuck at {values[-1]:.3f} m: unchanged over "
                    f"{STUCK_WINDOW_S:g} s of {'driving' if driving and name == 'front_m' else 'turning'} "
                    "(a sensor fault, or the robot is blocked)")

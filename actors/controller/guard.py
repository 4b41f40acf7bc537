"""Sensor sanity checks between the body's frames and the controller's algorithm.

Frames are validated for types by msgspec, not for values: a faulty (or spoofed) body can send a
negative, non-finite or absurd distance, readings stuck at one value, or no reading at all (None)
for a while. ``frame_fault`` names what makes a frame impossible: the gate of a controller
(``ControllerBase.refuse``) refuses such a frame before it is handled. ``SensorGuard`` keeps the
front sensor honest:

- a wall the front sensor saw does not vanish while the robot drives toward it: when the front
  reads None right after a distance, with the heading unchanged, the wall is kept at the
  distance reckoned from the wheel commands (a dropout, or the wall under the sensor's window);
- a distance must follow the robot's motion: the front one while it drives; while it turns,
  every one, when another sensor shows the turn. A distance unchanged over ``STUCK_WINDOW_S`` of
  motion is a stuck sensor (or a robot blocked by a wall) and ends the run, so that a contact
  never lasts more than a touch (a blocked spin is Motion.rotate_to's);
- a front sensor that reads nothing (None) cannot be told from an opening at any one moment, but
  a wall ahead cannot stay hidden for long: the sensor reads every distance of its window
  [sensor_min_m, sensor_max_m], so a robot driving toward a wall sees it before touching it. A
  front reading None all along a straight drive (the heading within RECKON_MAX_TURN_DEG) says the
  maze is open that far ahead; once the commanded distance exceeds the longest straight line the
  maze can hold (its longer side in cells of the pitch, ``MAX_SIDE`` when the size is unknown,
  with a margin for wheel slip and the heading's wobble) the sensor is stuck at no reading, or
  the robot is blocked, and the run ends. So the robot may push a wall for up to BLIND_MARGIN x
  side pitches of commanded driving first (docs/security.md, "Sensor faults").
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

import msgspec

from world.robot_model import RobotModel
from actors.controller.enums import ControllerFailure
from world.enums import angle_diff_deg
from bridge.messages import Frame
from world.dimensions import MAX_SIDE

_SENSORS = ("front_m", "left_m", "right_m")
"""The distance fields of a Frame."""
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
BLIND_MARGIN = 1.25
"""Commanded distance per metre of the longest straight line of a maze before a front reading
nothing all along is a fault: covers wheel slip (a body covering less than commanded) and the
heading's wobble within RECKON_MAX_TURN_DEG (cos 10 deg = 0.985)."""


def frame_fault(frame: Frame) -> str | None:
    """Why a frame cannot be a reading of a body (one line, kind first), or None if it can."""
    for name in _SENSORS:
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


def _held(readings: deque[Any]) -> bool:
    """Readings all distances, spread less than STUCK_SPREAD_M. The last two alone decide most
    frames: their difference can only be as large as the spread (rounding is monotonic)."""
    last, before = readings[-1], readings[-2]
    if last is None or before is None or abs(last - before) >= STUCK_SPREAD_M:
        return False
    return None not in readings and bool(max(readings) - min(readings) < STUCK_SPREAD_M)


class SensorGuard:
    """Reckons a wall the front sensor lost and detects a front sensor stuck while driving."""

    def __init__(self, *, model: RobotModel, pitch_m: float, side_cells: int = MAX_SIDE) -> None:
        self._model = model
        self.side_cells = side_cells
        """The longest straight line of the maze, in cells."""
        self.blind_limit_m = BLIND_MARGIN * side_cells * pitch_m
        """Commanded straight driving with the front reading nothing that ends the run."""
        self._blind: tuple[float, float] | None = None
        """(distance_m commanded, yaw_deg of the line) since the front last read a distance."""
        self._wall: tuple[float, float] | None = None
        """(distance_m, yaw_deg) of the wall ahead, reckoned since the front last read it."""
        window = max(2, round(STUCK_WINDOW_S / model.control_period_s) + 1)
        self._window = window
        self._recent: deque[tuple[Frame, float]] = deque(maxlen=window)
        """(frame, speed_m_s commanded after it) of the last frames."""
        self._series: dict[str, deque[Any]] = {name: deque(maxlen=window) for name in _SENSORS}
        """Each sensor's readings in the last frames (those of ``_recent``)."""

    def check(self, frame: Frame) -> Frame:
        """The frame the algorithm acts on; ControllerFailure if the front sensor is stuck."""
        self._check_stuck(frame)
        self._check_blind(frame)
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
        if self._blind is not None:
            self._blind = (self._blind[0] + speed_m_s * self._model.control_period_s, self._blind[1])

    def _check_blind(self, frame: Frame) -> None:
        """ControllerFailure once the front read nothing over more straight driving than the maze holds."""
        if frame.front_m is not None:
            self._blind = None
            return
        if self._blind is None or abs(angle_diff_deg(frame.yaw_deg, self._blind[1])) > RECKON_MAX_TURN_DEG:
            self._blind = (0.0, frame.yaw_deg)
            return
        if self._blind[0] > self.blind_limit_m:
            raise ControllerFailure(
                f"front sensor reads no wall over {self._blind[0]:.1f} m of straight driving, more than the "
                f"maze holds ({self.side_cells} cells of {self.blind_limit_m / BLIND_MARGIN / self.side_cells:.2f} m): stuck at "
                "no reading (a sensor fault, or the robot is blocked)")

    def _check_stuck(self, frame: Frame) -> None:
        """ControllerFailure if a sensor held still over the window while it should have changed:
        the front while driving, any sensor while turning and another one moved. Every frame
        goes through here, so the costlier tests run only when some sensor held still."""
        self._recent.append((frame, 0.0))
        for name, readings in self._series.items():
            readings.append(getattr(frame, name))
        if len(self._recent) < self._window:
            return
        still = {name: _held(readings) for name, readings in self._series.items()}
        if not any(still.values()):
            return
        frames = [f for f, _ in self._recent]
        series = {name: list(values) for name, values in self._series.items()}
        if still["front_m"] and all(abs(speed) >= MIN_DRIVE_M_S for _, speed in list(self._recent)[:-1]):
            raise self._stuck("front_m", series["front_m"][-1], "driving")
        first_yaw = frames[0].yaw_deg
        if max(abs(angle_diff_deg(f.yaw_deg, first_yaw)) for f in frames) < MIN_TURN_DEG:
            return
        moved = {name: len(set(values)) > 1 and not still[name] for name, values in series.items()}
        for name, values in series.items():
            if still[name] and any(moved[other] for other in series if other != name):
                raise self._stuck(name, values[-1], "turning")

    @staticmethod
    def _stuck(name: str, value_m: float, doing: str) -> ControllerFailure:
        return ControllerFailure(
            f"{name.removesuffix('_m')} sensor stuck at {value_m:.3f} m: unchanged over {STUCK_WINDOW_S:g} s of "
            f"{doing} (a sensor fault, or the robot is blocked)")

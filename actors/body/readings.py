"""What a body core reads and what a simulated one knows, as typed records with units in the names.

``SensorReading`` is one ``sense()``: the three proximity ranges (None where nothing is within
the sensor's window, "open"), the heading and whether the footprint is on the exit gate.
``GroundTruth`` is one ``truth()`` of a simulated body: the pose, the distance travelled and the
wall contacts. ``ControlClock`` is the robot time of a simulated core, which advances one
control period per ``apply``.
"""

from __future__ import annotations

from dataclasses import dataclass

from world.robot_model import RobotModel


@dataclass(frozen=True, slots=True, kw_only=True)
class SensorReading:
    """One reading of a body's sensors."""

    front_m: float | None
    left_m: float | None
    right_m: float | None
    yaw_deg: float
    """The heading, degrees in (-180, 180] (0 east, 90 north, counter-clockwise positive)."""
    gate: bool
    """The footprint is on the exit gate (the finish tape on the car)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class GroundTruth:
    """Where a simulated robot really is: pose, distance travelled and wall contacts."""

    x_m: float
    y_m: float
    yaw_deg: float
    """The heading, degrees in (-180, 180]."""
    distance_m: float
    """The distance travelled, forward or back."""
    contacts: int
    """Wall contact events so far (a contact that lasts several periods counts once)."""
    in_contact: bool
    """The robot touches a wall now."""


class ControlClock:
    """Robot time of a simulated core: ``apply`` counts one control period of the model."""

    _model: RobotModel
    _periods: int
    """Control periods applied so far."""

    @property
    def dt_s(self) -> float:
        """One control period: the time every ``apply`` simulates."""
        return self._model.control_period_s

    @property
    def time_s(self) -> float:
        """Robot time: applied control periods times the period."""
        return self._periods * self._model.control_period_s

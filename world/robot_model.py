"""The Freenove 4WD robot model shared by every body and by the controller.

One place for the car's dimensions, wheel and sensor geometry and the control/physics rates,
so that the kinematic body, the PyBullet body, the real car and the controller agree.
Frame convention: x forward, y left, z up (REP 103); yaw in the compass convention of the
report (EAST = 0, NORTH = 90 degrees, counter-clockwise positive).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TypeAlias

Wheels: TypeAlias = tuple[float, float]
"""Left and right wheel speeds, rad/s (skid-steer: the two wheels of a side turn together)."""


@dataclass(frozen=True, kw_only=True)
class SensorMount:
    """A proximity sensor: its name, position on the chassis and its beam direction."""

    name: str
    x_m: float
    y_m: float
    yaw_rad: float


@dataclass(frozen=True, kw_only=True)
class RobotModel:
    """Geometry and limits of the Freenove 4WD as the report describes it (SPEC §3)."""

    length_m: float = 0.25
    width_m: float = 0.15
    height_m: float = 0.06
    wheel_radius_m: float = 0.034
    """0.17 m/s at 5 rad/s, the report's measurement (0.47 m in 2.8 s)."""
    track_m: float = 0.14
    """Distance between the left and right wheel contact lines (skid-steer)."""
    sensor_min_m: float = 0.03
    sensor_max_m: float = 0.40
    """Readings are distances only inside [sensor_min_m, sensor_max_m]; outside is None (open)."""
    sensors: tuple[SensorMount, ...] = field(
        default_factory=lambda: (
            SensorMount(name="front", x_m=0.10, y_m=0.0, yaw_rad=0.0),
            SensorMount(name="left", x_m=0.0, y_m=0.04, yaw_rad=math.pi / 2),
            SensorMount(name="right", x_m=0.0, y_m=-0.04, yaw_rad=-math.pi / 2),
        )
    )
    """Front on the ultrasonic head; left/right on the sensor bracket at the chassis centre
    (lengthwise), so that driving on for the junction time after a side opens brings the
    centre of the robot to the centre of the junction cell (SPEC §2)."""
    control_period_s: float = 0.05
    physics_hz: int = 240

    def __post_init__(self) -> None:
        steps = self.physics_hz * self.control_period_s
        if abs(steps - round(steps)) > 1e-9:
            raise ValueError(
                f"control_period_s={self.control_period_s} is not an integer number of "
                f"physics steps at {self.physics_hz} Hz"
            )

    @property
    def physics_steps_per_control(self) -> int:
        """Physics steps in one control period (an integer by construction)."""
        return round(self.physics_hz * self.control_period_s)

    def linear_speed_m_s(self, wheel_rad_s: float) -> float:
        """Forward speed when all four wheels turn at wheel_rad_s."""
        return wheel_rad_s * self.wheel_radius_m

    def body_twist(self, left_rad_s: float, right_rad_s: float) -> tuple[float, float]:
        """Skid-steer forward speed (m/s) and yaw rate (rad/s) from the wheel speeds."""
        r = self.wheel_radius_m
        return r * (left_rad_s + right_rad_s) / 2.0, r * (right_rad_s - left_rad_s) / self.track_m

    def wheels_for_twist(self, speed_m_s: float, yaw_rate_rad_s: float) -> Wheels:
        """Left and right wheel speeds (rad/s) that produce the given twist."""
        r = self.wheel_radius_m
        half = yaw_rate_rad_s * self.track_m / 2.0
        return (speed_m_s - half) / r, (speed_m_s + half) / r

    def sensor(self, name: str) -> SensorMount:
        """The sensor mount called name."""
        for mount in self.sensors:
            if mount.name == name:
                return mount
        raise KeyError(name)


FREENOVE_4WD = RobotModel()
"""The default model used by every body and the controller."""

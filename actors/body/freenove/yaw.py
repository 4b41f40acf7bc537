"""Heading for the car: an MPU6050's integrated gyro z, or an estimate from the wheel commands.

Both report degrees in the compass convention (EAST 0, NORTH 90, counter-clockwise positive,
wrapped to (-180, 180]) starting from the heading the car is placed at. The gyro's bias is
averaged over a still moment at start. Without an IMU the yaw rate is the robot model's
skid-steer rate for the commanded wheel speeds times the calibrated spin gain, integrated
exactly between commands: good for short runs, it drifts with every slip.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Protocol

from actors.body.freenove.pca9685 import SMBusLike
from world.enums import wrap_deg
from world.robot_model import FREENOVE_4WD, RobotModel

MPU6050_ADDRESS = 0x68
CONFIG = 0x1A
GYRO_CONFIG = 0x1B
GYRO_ZOUT_H = 0x47
PWR_MGMT_1 = 0x6B
WHO_AM_I = 0x75
GYRO_FS_500 = 0x08
"""GYRO_CONFIG FS_SEL = 1: +-500 deg/s, above a full-duty spin (about 500 deg/s unslipped)."""
LSB_PER_DPS = 65.5
"""Gyro sensitivity at +-500 deg/s (131 LSB per deg/s at +-250, halved per FS_SEL step)."""


class YawSource(Protocol):
    """What the core reads the heading from."""

    def command(self, left_rad_s: float, right_rad_s: float, now_s: float) -> None: ...

    def read(self, now_s: float) -> float: ...


def mpu6050_present(bus: SMBusLike, address: int = MPU6050_ADDRESS) -> bool:
    """Whether something answers WHO_AM_I at the MPU6050's address."""
    try:
        bus.read_byte_data(address, WHO_AM_I)
    except OSError:
        return False
    return True


class MPU6050:
    """The gyro of an MPU6050: woken up, +-500 deg/s, 44 Hz low-pass filter."""

    def __init__(self, *, bus: SMBusLike, address: int = MPU6050_ADDRESS) -> None:
        self._bus = bus
        self._address = address
        bus.write_byte_data(address, PWR_MGMT_1, 0x01)  # awake, clocked from the X gyro's PLL
        bus.write_byte_data(address, CONFIG, 0x03)
        bus.write_byte_data(address, GYRO_CONFIG, GYRO_FS_500)

    def gyro_z_dps(self) -> float:
        """Yaw rate in deg/s, counter-clockwise positive (the chip's z axis points up)."""
        high, low = self._bus.read_i2c_block_data(self._address, GYRO_ZOUT_H, 2)
        raw = (high << 8) | low
        return (raw - 65536 if raw & 0x8000 else raw) / LSB_PER_DPS


class GyroYaw:
    """Integrates the gyro's z rate (bias removed) from one read to the next."""

    def __init__(
        self, *, imu: MPU6050, start_yaw_deg: float, clock: Callable[[], float] = time.monotonic,
        bias_samples: int = 100, sample_period_s: float = 0.005,
    ) -> None:
        self._imu = imu
        total = 0.0
        for _ in range(bias_samples):
            total += imu.gyro_z_dps()
            time.sleep(sample_period_s)
        self.bias_dps = total / bias_samples
        self._yaw_deg = start_yaw_deg
        self._last_s = clock()

    def command(self, left_rad_s: float, right_rad_s: float, now_s: float) -> None:
        """The motion changes now: integrate up to here with the rate it had until now."""
        self.read(now_s)

    def read(self, now_s: float) -> float:
        """The heading now: the rate read now, held over the time since the last read."""
        rate = self._imu.gyro_z_dps() - self.bias_dps
        self._yaw_deg += rate * (now_s - self._last_s)
        self._last_s = now_s
        return wrap_deg(self._yaw_deg)


class CommandYaw:
    """Dead reckoning of the heading from the wheel speeds actually commanded."""

    def __init__(self, *, start_yaw_deg: float, spin_gain: float, now_s: float, model: RobotModel = FREENOVE_4WD) -> None:
        self._model = model
        self._gain = spin_gain
        self._yaw_deg = start_yaw_deg
        self._rate_dps = 0.0
        self._last_s = now_s

    def command(self, left_rad_s: float, right_rad_s: float, now_s: float) -> None:
        """From now on the wheels turn at these speeds."""
        self.read(now_s)
        self._rate_dps = self._gain * math.degrees(self._model.body_twist(left_rad_s, right_rad_s)[1])

    def read(self, now_s: float) -> float:
        """The heading now."""
        self._yaw_deg += self._rate_dps * (now_s - self._last_s)
        self._last_s = now_s
        return wrap_deg(self._yaw_deg)

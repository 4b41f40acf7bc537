"""Assemble a car's drivers from its settings, on the real bus and pins or on the fakes'.

The same assembly serves both (actors.body.freenove.hardware picks one), so the
hardware double exercises the code the car runs; only the bus, the pin factory and the
distance sensors differ.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import Any

from actors.body.freenove.core import CarParts
from actors.body.freenove.pca9685 import PCA9685, Motors, PanServo, SMBusLike
from actors.body.freenove.ranging import RAW_RANGE_M, DistanceSensorLike, FixedRangers, PanRangers
from actors.body.freenove.settings import CarSettings
from actors.body.freenove.tape import Tape
from actors.body.freenove.yaw import MPU6050, CommandYaw, GyroYaw, YawSource, mpu6050_present

log = logging.getLogger("body.freenove")

MakeSensor = Callable[[str, tuple[int, int]], DistanceSensorLike]
"""make_sensor(name, (trigger, echo)) with name front, left, right or pan."""


def build_parts(
    *, settings: CarSettings, bus: SMBusLike, make_sensor: MakeSensor, pin_factory: Any = None, start_yaw_deg: float,
) -> CarParts:
    """Motors braked, rangers, heading and tape, ready for a FreenoveCore or mp-calibrate."""
    wiring = settings.wiring
    made: list[Any] = [bus]
    try:
        try:
            pwm = PCA9685(bus=bus)
        except OSError as exc:
            raise ValueError(f"no PCA9685 answers at 0x40 on I2C bus {wiring.i2c_bus} ({exc.strerror or exc})") from None
        motors = Motors(pwm=pwm)
        motors.brake()
        if wiring.rangers == "three":
            sensors = []
            for name, pins in (("front", wiring.front_pins), ("left", wiring.left_pins), ("right", wiring.right_pins)):
                sensors.append(make_sensor(name, pins))
                made.append(sensors[-1])
            rangers: Any = FixedRangers(front=sensors[0], left=sensors[1], right=sensors[2])
        else:
            sensor = make_sensor("pan", wiring.front_pins)
            made.append(sensor)
            rangers = PanRangers(sensor=sensor, servo=PanServo(pwm=pwm), settle_s=wiring.pan_settle_s)
        made = [bus, rangers]
        tape = Tape(pins=wiring.ir_pins, tape_level_high=wiring.tape_level_high, pin_factory=pin_factory)
        made.append(tape)
        yaw = _yaw(settings, bus, start_yaw_deg)
    except BaseException:
        for part in reversed(made):
            part.close()
        raise
    return CarParts(motors=motors, rangers=rangers, yaw=yaw, tape=tape, closers=(bus.close,))


def _yaw(settings: CarSettings, bus: SMBusLike, start_yaw_deg: float) -> YawSource:
    imu = settings.wiring.imu
    if imu != "none" and mpu6050_present(bus):
        gyro = GyroYaw(imu=MPU6050(bus=bus), start_yaw_deg=start_yaw_deg)
        log.info("yaw from the MPU6050 gyro (bias %.3f deg/s)", gyro.bias_dps)
        return gyro
    if imu == "mpu6050":
        raise ValueError(f"wiring.imu='mpu6050' but no MPU6050 answers on I2C bus {settings.wiring.i2c_bus} at 0x68")
    log.info("yaw estimated from the wheel commands (spin gain %.3f)", settings.calibration.spin_gain)
    return CommandYaw(start_yaw_deg=start_yaw_deg, spin_gain=settings.calibration.spin_gain, now_s=time.monotonic())


def real_bus_and_sensors(settings: CarSettings) -> tuple[SMBusLike, MakeSensor]:
    """The Pi's I2C bus and gpiozero distance sensors on the default pin factory (lgpio)."""
    from gpiozero import DistanceSensor
    from smbus2 import SMBus

    try:
        bus = SMBus(settings.wiring.i2c_bus)
    except OSError as exc:
        raise ValueError(f"I2C bus {settings.wiring.i2c_bus}: {exc.strerror or exc} "
                         "(enable I2C with raspi-config; is this the car?)") from None

    def make_sensor(name: str, pins: tuple[int, int]) -> DistanceSensorLike:
        trigger, echo = pins
        sensor: DistanceSensorLike = DistanceSensor(echo=echo, trigger=trigger, max_distance=RAW_RANGE_M, partial=True)
        return sensor

    return bus, make_sensor

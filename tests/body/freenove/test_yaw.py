"""Heading: the MPU6050's gyro (register decoding, bias, integration) and the command estimate."""

from __future__ import annotations

import math

import pytest

from actors.body.freenove import yaw as y
from actors.body.freenove.fake import FakeMPU6050, FakeSMBus
from world.robot_model import FREENOVE_4WD


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def gyro_bus(rate: list[float], bias_dps: float = 0.0) -> tuple[FakeSMBus, FakeMPU6050]:
    chip = FakeMPU6050(rate_dps=lambda: rate[0], bias_dps=bias_dps)
    return FakeSMBus({y.MPU6050_ADDRESS: chip}), chip


def test_the_gyro_is_woken_and_decoded_as_signed_deg_s() -> None:
    rate = [-100.0]
    bus, chip = gyro_bus(rate)
    assert y.mpu6050_present(bus)
    imu = y.MPU6050(bus=bus)
    assert chip.registers[y.PWR_MGMT_1] == 0x01 and chip.registers[y.GYRO_CONFIG] == 0x08  # +-500 deg/s
    assert imu.gyro_z_dps() == pytest.approx(-100.0, abs=1 / 65.5)
    rate[0] = 499.0
    assert imu.gyro_z_dps() == pytest.approx(499.0, abs=1 / 65.5)
    rate[0] = -900.0
    assert imu.gyro_z_dps() == pytest.approx(-500.3, abs=0.1)  # saturates at full scale


def test_no_mpu6050_means_no_answer_at_0x68() -> None:
    assert not y.mpu6050_present(FakeSMBus({}))


def test_the_bias_measured_at_rest_is_removed() -> None:
    rate = [0.0]
    bus, _ = gyro_bus(rate, bias_dps=1.5)
    clock = Clock()
    gyro = y.GyroYaw(imu=y.MPU6050(bus=bus), start_yaw_deg=90.0, clock=clock, bias_samples=20, sample_period_s=0.0)
    assert gyro.bias_dps == pytest.approx(1.5, abs=0.01)
    clock.t += 60.0
    assert gyro.read(clock.t) == pytest.approx(90.0, abs=0.5)  # uncorrected it would be 180


def test_the_gyro_rate_is_integrated_and_wrapped() -> None:
    rate = [0.0]
    bus, _ = gyro_bus(rate)
    clock = Clock()
    gyro = y.GyroYaw(imu=y.MPU6050(bus=bus), start_yaw_deg=170.0, clock=clock, bias_samples=5, sample_period_s=0.0)
    rate[0] = 40.0
    for _ in range(10):  # 40 deg/s for 0.5 s
        clock.t += 0.05
        heading = gyro.read(clock.t)
    assert heading == pytest.approx(-170.0, abs=0.05)


def test_without_imu_the_heading_follows_the_commanded_spin() -> None:
    left, right = FREENOVE_4WD.wheels_for_twist(0.0, 1.0)  # 1 rad/s counter-clockwise
    est = y.CommandYaw(start_yaw_deg=0.0, spin_gain=0.5, now_s=0.0)
    est.command(left, right, 0.0)
    assert est.read(1.0) == pytest.approx(math.degrees(0.5))
    est.command(0.0, 0.0, 2.0)
    assert est.read(5.0) == pytest.approx(math.degrees(1.0))  # turned until t=2, then stopped


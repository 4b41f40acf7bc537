"""The car's body core: watchdog, front guard, braking on errors and close, and the double."""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from actors.body.freenove.car import build_parts
from actors.body.freenove.core import FreenoveCore
from actors.body.freenove.fake import FakePCA9685, FakeSMBus
from actors.body.freenove.settings import CarSettings, Wiring
from actors.body.kinematic_sim import KinematicSim
from actors.body.readings import SensorReading
from world.geometry import World


@pytest.fixture
def stub_core(bus: FakeSMBus, chip: FakePCA9685, mock_factory: Any,
              stub_sensor: Any) -> Iterator[tuple[FreenoveCore, dict[str, Any]]]:
    """A core on the fake bus (no IMU) with stub sensors the test sets: (core, sensors)."""
    sensors = {name: stub_sensor(distance=1.0) for name in ("front", "left", "right")}
    settings = CarSettings(wiring=Wiring(imu="none"))
    parts = build_parts(settings=settings, bus=bus, make_sensor=lambda name, pins: sensors[name],
                        pin_factory=mock_factory, start_yaw_deg=90.0)
    core = FreenoveCore(parts=parts, calibration=settings.calibration)
    yield core, sensors
    core.close()


def _queued_s(*threads: int) -> float:
    """Seconds these threads of this process have waited in the run queue so far (schedstat)."""
    return sum(int(Path(f"/proc/self/task/{tid}/schedstat").read_text().split()[1]) for tid in threads) / 1e9


def test_the_watchdog_brakes_every_motor_within_0_35_s(fake_core: Any) -> None:
    core, car = fake_core()
    threads = (core._watchdog.native_id, threading.get_native_id())
    queued_before_s = _queued_s(*threads)
    core.apply(6.0, 6.0)
    last_command = time.monotonic()
    assert all(d > 0 for d in car.pca.duties())
    while any(car.pca.duties()) and time.monotonic() - last_command < 2.0:
        time.sleep(0.001)
    stopped_after_s = time.monotonic() - last_command
    assert car.pca.duties() == (0, 0, 0, 0)
    # 0.35 s of the threads' own time: on a busy machine the watchdog (and this test's polling)
    # may wait for a CPU, which no code can shorten.
    waited_s = _queued_s(*threads) - queued_before_s
    assert 0.30 <= stopped_after_s <= 0.35 + waited_s, (stopped_after_s, waited_s)
    assert core.watchdog_stops == 1
    stopped = core.truth()
    time.sleep(0.1)
    now = core.truth()
    assert (now.x_m, now.y_m) == (stopped.x_m, stopped.y_m)  # the simulated car has stopped too


def test_commands_every_period_keep_the_wheels_turning(fake_core: Any) -> None:
    core, car = fake_core()
    deadline = time.monotonic() + 0.8
    while time.monotonic() < deadline:
        core.sense()
        core.apply(4.0, 4.0)
        time.sleep(0.05)
        assert all(d > 0 for d in car.pca.duties())
    assert core.watchdog_stops == 0


def test_a_front_echo_under_5_cm_blocks_forward_motion_only(stub_core: Any) -> None:
    core, sensors = stub_core
    sensors["front"].distance = 0.04
    core.sense()
    core.apply(5.0, 5.0)
    assert core.duties == (0, 0, 0, 0)
    core.apply(-5.0, -5.0)
    assert all(d < 0 for d in core.duties)  # backing away is allowed
    core.apply(-3.0, 3.0)
    left_front, left_rear, right_front, right_rear = core.duties
    assert left_front < 0 < right_front and left_front == -right_front  # so is spinning
    core.apply(4.0, 6.0)  # a forward arc keeps only its spin: -1, +1 rad/s
    assert core.duties == (-228, -228, 228, 228)  # 1 rad/s: 4095 / 18 duty
    sensors["front"].distance = 0.06
    core.sense()
    core.apply(5.0, 5.0)
    assert all(d > 0 for d in core.duties)


def test_sense_maps_raw_echoes_to_the_report_window(stub_core: Any) -> None:
    core, sensors = stub_core
    sensors["front"].distance, sensors["left"].distance, sensors["right"].distance = 0.02, 0.30, 0.55
    assert core.sense() == SensorReading(front_m=None, left_m=0.30, right_m=None, yaw_deg=90.0, gate=False)


def test_an_exception_while_sensing_brakes_first(stub_core: Any) -> None:
    core, sensors = stub_core
    core.apply(5.0, 5.0)

    class Broken:
        max_distance = 2.0

        @property
        def distance(self) -> float:
            raise OSError("echo timeout")

    core._parts.rangers._sensors = (Broken(), sensors["left"], sensors["right"])
    with pytest.raises(OSError, match="echo timeout"):
        core.sense()
    assert core.duties == (0, 0, 0, 0)


def test_an_exception_while_applying_brakes_first(stub_core: Any) -> None:
    core, _ = stub_core
    core.apply(5.0, 5.0)
    with pytest.raises(ValueError):
        core.apply(math.nan, 5.0)
    assert core.duties == (0, 0, 0, 0)


def test_close_brakes_releases_and_can_be_repeated(stub_core: Any, bus: FakeSMBus, chip: FakePCA9685) -> None:
    core, sensors = stub_core
    core.apply(5.0, -5.0)
    core.close()
    assert chip.duties() == (0, 0, 0, 0)
    assert bus.closed and all(s.closed for s in sensors.values())
    core.close()
    with pytest.raises(RuntimeError, match="closed"):
        core.apply(1.0, 1.0)


def test_the_double_senses_what_the_kinematic_body_senses(fake_core: Any, maze_1: World) -> None:
    core, _ = fake_core()
    assert core.sense() == KinematicSim(world=maze_1).sense()
    assert core.truth() == KinematicSim(world=maze_1).truth()


def test_the_double_drives_at_the_commanded_speed_and_its_gyro_follows(fake_core: Any) -> None:
    core, _ = fake_core()
    start = core.truth()
    t0 = time.monotonic()
    while time.monotonic() - t0 < 0.5:
        core.sense()
        core.apply(5.0, 5.0)
        time.sleep(0.02)
    core.apply(0.0, 0.0)
    elapsed = time.monotonic() - t0
    pose = core.truth()
    assert pose.distance_m == pytest.approx(5.0 * 0.034 * elapsed, abs=0.01)  # uncalibrated table, exact inverse
    assert (pose.x_m, pose.contacts) == (start.x_m, 0) and pose.y_m > start.y_m
    t0 = time.monotonic()
    while time.monotonic() - t0 < 0.5:
        core.sense()
        core.apply(-3.0, 3.0)
        time.sleep(0.02)
    core.apply(0.0, 0.0)
    time.sleep(0.02)
    yaw = core.sense().yaw_deg
    assert yaw > 100.0
    assert yaw == pytest.approx(core.truth().yaw_deg, abs=0.5)  # gyro bias 0.4 deg/s calibrated away


def test_auto_imu_uses_the_mpu6050_if_one_answers_else_the_command_estimate(maze_1: World) -> None:
    from actors.body.freenove.fake import fake_parts
    from actors.body.freenove.yaw import CommandYaw, GyroYaw

    for with_imu, kind in ((False, CommandYaw), (True, GyroYaw)):
        parts, _ = fake_parts(settings=CarSettings(), world=maze_1, start_yaw_deg=90.0, with_imu=with_imu)
        assert isinstance(parts.yaw, kind)
        parts.close()
    with pytest.raises(ValueError, match="wiring.imu='mpu6050' but no MPU6050 answers"):
        fake_parts(settings=CarSettings(wiring=Wiring(imu="mpu6050")), world=maze_1, start_yaw_deg=90.0, with_imu=False)

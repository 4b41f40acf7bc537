"""A hardware-free double of the car: a fake I2C bus, gpiozero mock pins and fake sensors, all
answering from a simulated robot in a maze.

The fake PCA9685 keeps a register file and records every write; the duties in its motor
registers are turned back into wheel speeds (through the car's true wheel tables, by default
the ones the core drives with) and integrated by the kinematic model in real time, at the
physics rate, on every bus access or sensor read. The fake MPU6050 answers gyro reads with the
simulated yaw rate plus a bias, the fake distance sensors ray-cast from the simulated pose
(also the pan sensor, from the servo pulse in the fake PCA9685), and the IR mock pins go high
while the robot's footprint overlaps the exit gate.
"""

from __future__ import annotations

import dataclasses
import errno
import math
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any
import numpy as np

from actors.body.freenove import pca9685 as pca
from actors.body.freenove import yaw as mpu
from actors.body.freenove.car import build_parts
from actors.body.freenove.core import CarParts
from actors.body.freenove.ranging import RAW_RANGE_M
from actors.body.freenove.settings import Calibration, CarSettings, Wiring
from actors.body.kinematic_sim import KinematicSim
from actors.body.readings import GroundTruth
from world.robot_model import FREENOVE_4WD, RobotModel
from world.geometry import World
from world.raycast import cast_rays, footprint_corners, rect_overlaps


class FakeDevice:
    """A register file on the fake bus; block accesses auto-increment when ``increments``."""

    def __init__(self) -> None:
        self.registers = bytearray(256)

    def increments(self) -> bool:
        return True

    def write(self, register: int, value: int) -> None:
        self.registers[register] = value

    def write_block(self, register: int, data: Sequence[int]) -> None:
        """One write transaction."""
        step = 1 if self.increments() else 0
        for k, value in enumerate(data):
            self.write(register + k * step, value)

    def read(self, register: int) -> int:
        return self.registers[register]


class FakeSMBus:
    """An ``smbus2.SMBus`` stand-in: routes by address, records every write, thread-safe."""

    def __init__(self, devices: dict[int, FakeDevice]) -> None:
        self.devices = devices
        self.writes: list[tuple[int, int, tuple[int, ...]]] = []
        """(address, first register, bytes) of every write transaction, in order."""
        self.closed = False
        self._lock = threading.RLock()

    def _device(self, address: int) -> FakeDevice:
        if self.closed:
            raise OSError(errno.EBADF, "the bus is closed")
        try:
            return self.devices[address]
        except KeyError:
            raise OSError(errno.EREMOTEIO, f"no device at 0x{address:02x}") from None

    def write_byte_data(self, i2c_addr: int, register: int, value: int) -> None:
        self.write_i2c_block_data(i2c_addr, register, [value])

    def write_i2c_block_data(self, i2c_addr: int, register: int, data: Sequence[int]) -> None:
        with self._lock:
            device = self._device(i2c_addr)
            if not 1 <= len(data) <= 32 or any(not 0 <= b <= 255 for b in data):
                raise ValueError(f"bad I2C block {list(data)}")
            self.writes.append((i2c_addr, register, tuple(data)))
            device.write_block(register, data)

    def read_byte_data(self, i2c_addr: int, register: int) -> int:
        return self.read_i2c_block_data(i2c_addr, register, 1)[0]

    def read_i2c_block_data(self, i2c_addr: int, register: int, length: int) -> list[int]:
        with self._lock:
            device = self._device(i2c_addr)
            step = 1 if device.increments() else 0
            return [device.read(register + k * step) for k in range(length)]

    def close(self) -> None:
        self.closed = True


class FakePCA9685(FakeDevice):
    """The PWM chip's registers: asleep at power-on, PRESCALE writable only asleep."""

    def __init__(self, *, on_change: Callable[[], None] = lambda: None) -> None:
        super().__init__()
        self.registers[pca.MODE1] = pca.SLEEP | 0x01  # power-on: asleep, ALLCALL
        self.registers[pca.PRESCALE] = 30  # power-on default (200 Hz)
        self._on_change = on_change

    def increments(self) -> bool:
        return bool(self.registers[pca.MODE1] & pca.AUTO_INCREMENT)

    def write(self, register: int, value: int) -> None:
        if register == pca.PRESCALE and not self.registers[pca.MODE1] & pca.SLEEP:
            return  # the chip ignores it while awake
        super().write(register, value)

    def write_block(self, register: int, data: Sequence[int]) -> None:
        """One transaction; then the outputs change, all at once."""
        super().write_block(register, data)
        self._on_change()

    def off_count(self, channel: int) -> int:
        base = pca.LED0_ON_L + 4 * channel
        return self.registers[base + 2] | (self.registers[base + 3] & 0x0F) << 8

    def duties(self) -> tuple[int, ...]:
        """Each motor's duty (wheel order) as its channel pair expresses it."""
        return tuple(pca.duty_from_counts(self.off_count(m.forward), self.off_count(m.reverse))
                     for m in pca.FREENOVE_MOTORS)

    def pulse_us(self, channel: int) -> float:
        """A servo channel's pulse width, from the off count and the prescale."""
        period_s = (self.registers[pca.PRESCALE] + 1) / pca.OSCILLATOR_HZ
        return self.off_count(channel) * period_s * 1e6


class FakeMPU6050(FakeDevice):
    """Answers WHO_AM_I and, once woken, gyro z at the full scale GYRO_CONFIG selects."""

    def __init__(self, *, rate_dps: Callable[[], float], bias_dps: float = 0.0) -> None:
        super().__init__()
        self.registers[mpu.WHO_AM_I] = 0x68
        self.registers[mpu.PWR_MGMT_1] = 0x40  # power-on: asleep
        self._rate_dps = rate_dps
        self.bias_dps = bias_dps

    def read(self, register: int) -> int:
        if register in (mpu.GYRO_ZOUT_H, mpu.GYRO_ZOUT_H + 1) and not self.registers[mpu.PWR_MGMT_1] & 0x40:
            full_scale = (self.registers[mpu.GYRO_CONFIG] >> 3) & 0x03
            lsb = round((self._rate_dps() + self.bias_dps) * 131.0 / 2**full_scale)
            raw = max(-32768, min(32767, lsb)) & 0xFFFF
            return raw >> 8 if register == mpu.GYRO_ZOUT_H else raw & 0xFF
        return super().read(register)


class FakeDistanceSensor:
    """gpiozero DistanceSensor's distance/max_distance, ray-cast in the simulated maze."""

    def __init__(self, *, measure: Callable[[], float], max_distance: float = RAW_RANGE_M) -> None:
        self._measure = measure
        self.max_distance = max_distance

    @property
    def distance(self) -> float:
        return min(self._measure(), self.max_distance)

    def close(self) -> None:
        """Nothing to release."""


class FakeCar:
    """The simulated robot behind the fakes, advanced in real time."""

    PHYSICS_HZ = 240

    def __init__(
        self, *, world: World, wiring: Wiring = Wiring(), true_wheels: Calibration = Calibration(),
        model: RobotModel = FREENOVE_4WD, noise_sigma_m: float = 0.0, seed: int = 0,
        gyro_bias_dps: float = 0.4, with_imu: bool = True,
    ) -> None:
        from gpiozero.pins.mock import MockFactory

        self.world = world
        self.wiring = wiring
        self._true = true_wheels
        self._model = model
        self._step_s = 1.0 / self.PHYSICS_HZ
        self.sim = KinematicSim(world=world, model=dataclasses.replace(model, control_period_s=self._step_s))
        self._sigma = noise_sigma_m
        self._rng = np.random.default_rng(seed)
        self._lock = threading.RLock()
        self._t_s = time.monotonic()
        self._wheels = (0.0, 0.0)
        self._yaw_rate_dps = 0.0
        self.pca = FakePCA9685(on_change=self._motors_changed)
        devices: dict[int, FakeDevice] = {pca.I2C_ADDRESS: self.pca}
        if with_imu:
            self.imu = FakeMPU6050(rate_dps=self.yaw_rate_dps, bias_dps=gyro_bias_dps)
            devices[mpu.MPU6050_ADDRESS] = self.imu
        self.bus = FakeSMBus(devices)
        self.pin_factory = MockFactory()
        self._ir_pins = [self.pin_factory.pin(p) for p in wiring.ir_pins]
        self._on_tape = True
        self._update_tape()

    def advance(self) -> None:
        """Integrate the current wheel speeds up to now, in physics steps."""
        with self._lock:
            steps = math.floor((time.monotonic() - self._t_s) / self._step_s)
            if steps <= 0:
                return
            self._t_s += steps * self._step_s
            if self._wheels == (0.0, 0.0):
                self._yaw_rate_dps = 0.0
            else:
                for _ in range(steps):
                    before_deg = self.sim.truth().yaw_deg
                    self.sim.apply(*self._wheels)
                    turned = math.remainder(self.sim.truth().yaw_deg - before_deg, 360.0)
                self._yaw_rate_dps = turned / self._step_s
            self._update_tape()

    def _motors_changed(self) -> None:
        with self._lock:
            self.advance()
            self._wheels = self._true.side_speeds(self.pca.duties())

    def _update_tape(self) -> None:
        pose = self.sim.truth()
        corners = footprint_corners(pose.x_m, pose.y_m, math.radians(pose.yaw_deg), self._model.length_m,
                                    self._model.width_m)
        on = bool(rect_overlaps(self.world.gate_box, corners)[0])
        if on != self._on_tape:
            self._on_tape = on
            for pin in self._ir_pins:
                if on == self.wiring.tape_level_high:
                    pin.drive_high()
                else:
                    pin.drive_low()

    def yaw_rate_dps(self) -> float:
        """The robot's actual yaw rate over the last physics step (what a gyro measures)."""
        self.advance()
        return self._yaw_rate_dps

    def truth(self) -> GroundTruth:
        """The simulated robot's ground truth now."""
        self.advance()
        return self.sim.truth()

    def range_m(self, name: str) -> float:
        """Distance along a sensor's beam to the nearest wall (with noise), inf if none in range.
        The pan sensor sits on the front mount, turned by the servo's angle."""
        with self._lock:
            self.advance()
            if name == "pan":
                mount = self._model.sensor("front")
                angle_deg = (self.pca.pulse_us(pca.PAN_CHANNEL) - 500.0) * 180.0 / 2000.0
                beam_rad = math.radians(angle_deg - 90.0)
            else:
                mount = self._model.sensor(name)
                beam_rad = mount.yaw_rad
            pose = self.sim.truth()
            x, y, yaw = pose.x_m, pose.y_m, math.radians(pose.yaw_deg)
            c, s = math.cos(yaw), math.sin(yaw)
            origin = np.array([[x + mount.x_m * c - mount.y_m * s, y + mount.x_m * s + mount.y_m * c]])
            dist = float(cast_rays(self.world.wall_boxes, origin, np.array([yaw + beam_rad]), RAW_RANGE_M)[0])
            if self._sigma > 0.0 and math.isfinite(dist):
                dist += float(self._rng.normal(0.0, self._sigma))
            return max(dist, 0.0)

    def make_sensor(self, name: str, pins: tuple[int, int]) -> FakeDistanceSensor:
        """A fake HC-SR04 (the pins only matter on the car)."""
        return FakeDistanceSensor(measure=lambda: self.range_m(name))

    def close(self) -> None:
        """Release the mock pins."""
        self.pin_factory.close()



def fake_parts(*, settings: CarSettings, world: World, start_yaw_deg: float, **car_options: Any) -> tuple[CarParts, FakeCar]:
    """The car's drivers on a FakeCar in world (its true wheels: the settings' calibration)."""
    car = FakeCar(world=world, wiring=settings.wiring, true_wheels=settings.calibration, **car_options)
    try:
        parts = build_parts(settings=settings, bus=car.bus, make_sensor=car.make_sensor,
                            pin_factory=car.pin_factory, start_yaw_deg=start_yaw_deg)
    except BaseException:
        car.close()
        raise
    parts.closers = (*parts.closers, car.close)
    return parts, car

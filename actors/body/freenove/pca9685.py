"""The PCA9685 PWM driver of the Freenove 4WD board, the four motors and the pan servo.

Our own small driver over any SMBus-like object (``smbus2.SMBus`` on the car, the fake bus in
tests). The chip runs at 50 Hz (the servos need it; the motors' H-bridges accept it), 12-bit:
each channel's output is high from count ON to count OFF of 4096. The four motors sit on
channels 0-7 as the vendor's ``Motor.py`` wires them (docs/freenove.md cites it): each motor
has a forward and a reverse channel; duty d > 0 drives the forward channel at d counts and
holds the reverse one low, d < 0 the other way round, d = 0 drives both high (brake). All
eight motor channels are written in one auto-increment block, so the four wheels change
together in one I2C transaction.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

I2C_ADDRESS = 0x40
MODE1 = 0x00
MODE2 = 0x01
LED0_ON_L = 0x06
PRESCALE = 0xFE
RESTART = 0x80
AUTO_INCREMENT = 0x20
SLEEP = 0x10
OUTDRV = 0x04
"""MODE2: totem-pole outputs (the board's motor drivers are logic inputs)."""
OSCILLATOR_HZ = 25_000_000
COUNTS = 4096
MAX_DUTY = 4095
PWM_HZ = 50.0


class SMBusLike(Protocol):
    """The part of ``smbus2.SMBus`` the drivers use."""

    def write_byte_data(self, i2c_addr: int, register: int, value: int) -> None: ...

    def read_byte_data(self, i2c_addr: int, register: int) -> int: ...

    def write_i2c_block_data(self, i2c_addr: int, register: int, data: Sequence[int]) -> None: ...

    def read_i2c_block_data(self, i2c_addr: int, register: int, length: int) -> list[int]: ...

    def close(self) -> None: ...


def prescale_for(freq_hz: float) -> int:
    """The PRESCALE register value for an output frequency: 121 at 50 Hz."""
    value = round(OSCILLATOR_HZ / (COUNTS * freq_hz)) - 1
    if not 3 <= value <= 255:
        raise ValueError(f"PWM frequency {freq_hz} Hz is outside the PCA9685's range (24-1526 Hz)")
    return value


class PCA9685:
    """One PCA9685 at ``address`` on ``bus``, set up for ``freq_hz`` with auto-increment."""

    def __init__(self, *, bus: SMBusLike, address: int = I2C_ADDRESS, freq_hz: float = PWM_HZ) -> None:
        self._bus = bus
        self._address = address
        self.freq_hz = freq_hz
        self._lock = threading.Lock()  # motors, watchdog and servo sweep share the chip
        prescale = prescale_for(freq_hz)
        with self._lock:
            bus.write_byte_data(address, MODE2, OUTDRV)
            bus.write_byte_data(address, MODE1, AUTO_INCREMENT | SLEEP)  # PRESCALE is writable only asleep
            bus.write_byte_data(address, PRESCALE, prescale)
            bus.write_byte_data(address, MODE1, AUTO_INCREMENT)
            time.sleep(0.0005)  # the oscillator needs 500 us after wake-up before RESTART
            bus.write_byte_data(address, MODE1, AUTO_INCREMENT | RESTART)

    def set_off_counts(self, first_channel: int, off_counts: Sequence[int]) -> None:
        """Channels first_channel.. go high at count 0 and low at their off count, in one block."""
        data: list[int] = []
        for off in off_counts:
            if not 0 <= off <= MAX_DUTY:
                raise ValueError(f"PWM off count {off} is outside 0..{MAX_DUTY}")
            data += [0, 0, off & 0xFF, off >> 8]
        with self._lock:
            self._bus.write_i2c_block_data(self._address, LED0_ON_L + 4 * first_channel, data)

    def set_pulse_us(self, channel: int, pulse_us: float) -> None:
        """A high pulse of pulse_us microseconds every period (servos)."""
        self.set_off_counts(channel, [round(pulse_us * 1e-6 * self.freq_hz * COUNTS)])


@dataclass(frozen=True, kw_only=True)
class MotorChannels:
    """A motor's name and the PCA9685 channels that drive it forward and in reverse."""

    name: str
    forward: int
    reverse: int


FREENOVE_MOTORS = (
    MotorChannels(name="left_front", forward=1, reverse=0),
    MotorChannels(name="left_rear", forward=2, reverse=3),
    MotorChannels(name="right_front", forward=7, reverse=6),
    MotorChannels(name="right_rear", forward=5, reverse=4),
)
"""The vendor's wiring: Motor.py's left_Upper (0, 1), left_Lower (3, 2), right_Upper (6, 7)
and right_Lower (4, 5) wheels; the second channel of each pair is the one driven for duty > 0."""
WHEELS = tuple(m.name for m in FREENOVE_MOTORS)


def clamp_duty(duty: float) -> int:
    """A duty rounded to an integer and clamped to -4095..4095."""
    return max(-MAX_DUTY, min(MAX_DUTY, round(duty)))


def pair_counts(duty: int) -> tuple[int, int]:
    """(forward channel, reverse channel) off counts for a clamped duty; 0 brakes (both high)."""
    if duty > 0:
        return duty, 0
    if duty < 0:
        return 0, -duty
    return MAX_DUTY, MAX_DUTY


def duty_from_counts(forward: int, reverse: int) -> int:
    """The duty a channel pair expresses (the inverse of pair_counts); equal counts stop."""
    return 0 if forward == reverse else forward - reverse


class Motors:
    """The four wheel motors on their channel pairs: signed duties, clamped, written at once."""

    def __init__(self, *, pwm: PCA9685, channels: Sequence[MotorChannels] = FREENOVE_MOTORS) -> None:
        self._pwm = pwm
        self._channels = tuple(channels)
        used = sorted(c for m in self._channels for c in (m.forward, m.reverse))
        if used != list(range(used[0], used[0] + len(used))):
            raise ValueError(f"motor channels {used} are not one contiguous block")
        self._first = used[0]
        self.duties: tuple[int, ...] = (0,) * len(self._channels)
        """The duties last written, in channel-table order."""

    def set_duties(self, duties: Sequence[float]) -> tuple[int, ...]:
        """Write one signed duty per motor (clamped to +-4095); returns what was written."""
        if len(duties) != len(self._channels):
            raise ValueError(f"{len(duties)} duties for {len(self._channels)} motors")
        clamped = tuple(clamp_duty(d) for d in duties)
        counts = [0] * (2 * len(self._channels))
        for motor, duty in zip(self._channels, clamped):
            counts[motor.forward - self._first], counts[motor.reverse - self._first] = pair_counts(duty)
        self._pwm.set_off_counts(self._first, counts)
        self.duties = clamped
        return clamped

    def brake(self) -> None:
        """Every motor to duty 0 (both channels high: the H-bridge brakes)."""
        self.set_duties((0,) * len(self._channels))


PAN_CHANNEL = 8
"""The vendor's servo '0' (the ultrasonic head's pan) is on PCA9685 channel 8."""


def servo_pulse_us(angle_deg: float) -> float:
    """Pan pulse width for an angle counter-clockwise from the car's right: 0 deg (right)
    500 us, 90 deg (ahead) 1500 us, 180 deg (left) 2500 us (the vendor's mapping on channel 8
    is 2500 - angle / 0.09 us with its angle measured from the left)."""
    if not 0.0 <= angle_deg <= 180.0:
        raise ValueError(f"pan angle {angle_deg} deg is outside 0..180")
    return 500.0 + angle_deg * 2000.0 / 180.0


class PanServo:
    """The ultrasonic head's pan servo on one PCA9685 channel."""

    def __init__(self, *, pwm: PCA9685, channel: int = PAN_CHANNEL) -> None:
        self._pwm = pwm
        self._channel = channel

    def point(self, angle_deg: float) -> None:
        """Turn the head to angle_deg (0 right, 90 ahead, 180 left)."""
        self._pwm.set_pulse_us(self._channel, servo_pulse_us(angle_deg))

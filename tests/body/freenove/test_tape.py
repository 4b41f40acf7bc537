"""The finish tape on gpiozero mock pins: explicit polarity, all three sensors needed."""

from __future__ import annotations

from typing import Any

import pytest
from gpiozero import LineSensor

from actors.body.freenove.tape import Tape

PINS = (14, 15, 23)


def drive(factory: Any, levels: tuple[int, int, int]) -> None:
    for pin, level in zip(PINS, levels):
        factory.pin(pin).drive_high() if level else factory.pin(pin).drive_low()


def test_the_goal_is_all_three_sensors_high_over_black(mock_factory: Any) -> None:
    tape = Tape(pins=PINS, pin_factory=mock_factory)
    drive(mock_factory, (1, 1, 1))
    assert tape.over() == (True, True, True) and tape.on_tape()
    drive(mock_factory, (1, 0, 1))
    assert tape.over() == (True, False, True) and not tape.on_tape()
    drive(mock_factory, (0, 0, 0))
    assert not tape.on_tape()
    tape.close()


def test_inverted_modules_see_the_tape_when_low(mock_factory: Any) -> None:
    tape = Tape(pins=PINS, tape_level_high=False, pin_factory=mock_factory)
    drive(mock_factory, (0, 0, 0))
    assert tape.on_tape()
    drive(mock_factory, (1, 1, 1))
    assert not tape.on_tape()
    tape.close()


def test_gpiozero_line_detected_is_the_inverse_of_the_vendor_value(mock_factory: Any) -> None:
    # Why Tape does not use LineSensor.line_detected: over black the module's pin is high, the
    # vendor's value is 1, and gpiozero calls that "no line".
    sensor = LineSensor(14, pin_factory=mock_factory, queue_len=1, sample_rate=1000)
    mock_factory.pin(14).drive_high()
    assert sensor.wait_for_no_line(1.0)
    assert sensor.value == 1 and sensor.line_detected is False
    sensor.close()


@pytest.mark.parametrize("pin", PINS)
def test_each_ir_pin_matters(mock_factory: Any, pin: int) -> None:
    tape = Tape(pins=PINS, pin_factory=mock_factory)
    drive(mock_factory, (1, 1, 1))
    mock_factory.pin(pin).drive_low()
    assert not tape.on_tape()
    tape.close()

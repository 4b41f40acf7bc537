"""The rangers: raw echoes, the report's 0.03-0.40 m window, and the pan sweep."""

from __future__ import annotations

import time
from typing import Any

import pytest

from actors.body.freenove import pca9685 as pca
from actors.body.freenove.fake import FakePCA9685, FakeSMBus
from actors.body.freenove.ranging import FixedRangers, PanRangers, echo_m, window


@pytest.mark.parametrize(("raw", "reading"), [
    (None, None), (0.02, None), (0.0299, None), (0.03, 0.03), (0.25, 0.25), (0.40, 0.40), (0.4001, None), (1.5, None),
])
def test_window_keeps_only_0_03_to_0_40_m(raw: float | None, reading: float | None) -> None:
    assert window(raw) == reading


def test_no_echo_reads_as_none(stub_sensor: Any) -> None:
    # gpiozero's DistanceSensor reads its max_distance when no echo came back.
    assert echo_m(stub_sensor(distance=2.0, max_distance=2.0)) is None
    assert echo_m(stub_sensor(distance=1.99, max_distance=2.0)) == 1.99


def test_fixed_rangers_read_front_left_right_and_close_all(stub_sensor: Any) -> None:
    front, left, right = stub_sensor(0.21), stub_sensor(0.02), stub_sensor(2.0)
    rangers = FixedRangers(front=front, left=left, right=right)
    assert rangers.read() == (0.21, 0.02, None)
    rangers.close()
    assert front.closed and left.closed and right.closed


class PanStub:
    """A sensor on the fake PCA9685's pan channel: 0.30 m to the right, 0.20 ahead, 0.10 left."""

    max_distance = 2.0

    def __init__(self, chip: FakePCA9685) -> None:
        self._chip = chip
        self.closed = False

    @property
    def distance(self) -> float:
        pulse = self._chip.pulse_us(pca.PAN_CHANNEL)
        return 0.30 if pulse < 1000 else 0.20 if pulse < 2000 else 0.10

    def close(self) -> None:
        self.closed = True


def test_the_pan_sensor_sweeps_right_front_left(bus: FakeSMBus, chip: FakePCA9685) -> None:
    sensor = PanStub(chip)
    rangers = PanRangers(sensor=sensor, servo=pca.PanServo(pwm=pca.PCA9685(bus=bus)), settle_s=0.01)
    assert rangers.read() == (0.20, 0.10, 0.30)  # a full sweep happened before the first read
    time.sleep(0.1)
    rangers.close()
    pan_register = pca.LED0_ON_L + 4 * pca.PAN_CHANNEL
    offs = [data[2] | data[3] << 8 for _, reg, data in bus.writes if reg == pan_register]
    assert offs[:5] == [102, 307, 512, 102, 307]  # right, ahead, left, then the loop: right, ahead...
    assert offs[-1] == 307 and sensor.closed  # left looking ahead


def test_a_failing_sweep_surfaces_in_read(bus: FakeSMBus, chip: FakePCA9685) -> None:
    class Failing(PanStub):
        reads = 0

        @property
        def distance(self) -> float:
            Failing.reads += 1
            if Failing.reads > 3:
                raise OSError("echo pin gone")
            return 0.2

    rangers = PanRangers(sensor=Failing(chip), servo=pca.PanServo(pwm=pca.PCA9685(bus=bus)), settle_s=0.01)
    time.sleep(0.1)
    with pytest.raises(RuntimeError, match="echo pin gone"):
        rangers.read()
    rangers.close()

"""The PCA9685 driver, the motors and the pan servo, checked register by register on the fake bus."""

from __future__ import annotations

import pytest

from actors.body.freenove import pca9685 as pca
from actors.body.freenove.fake import FakePCA9685, FakeSMBus

# The vendor's Motor.py: (forward channel, reverse channel) of each wheel.
VENDOR_PAIRS = {"left_front": (1, 0), "left_rear": (2, 3), "right_front": (7, 6), "right_rear": (5, 4)}


def counts(chip: FakePCA9685, channel: int) -> tuple[int, int]:
    """(ON, OFF) counts of a channel, from its four registers."""
    base = pca.LED0_ON_L + 4 * channel
    r = chip.registers
    return r[base] | r[base + 1] << 8, r[base + 2] | r[base + 3] << 8


def test_prescale_is_121_at_50_hz_written_while_asleep(bus: FakeSMBus, chip: FakePCA9685) -> None:
    assert pca.prescale_for(50.0) == 121
    pca.PCA9685(bus=bus)
    # The fake chip, like the real one, ignores PRESCALE unless MODE1.SLEEP is set.
    assert chip.registers[pca.PRESCALE] == 121
    mode1 = chip.registers[pca.MODE1]
    assert mode1 & pca.AUTO_INCREMENT and not mode1 & pca.SLEEP
    assert chip.registers[pca.MODE2] == pca.OUTDRV
    sleep_write = bus.writes.index((pca.I2C_ADDRESS, pca.MODE1, (pca.AUTO_INCREMENT | pca.SLEEP,)))
    assert bus.writes.index((pca.I2C_ADDRESS, pca.PRESCALE, (121,))) == sleep_write + 1


def test_a_frequency_outside_the_chip_is_refused() -> None:
    with pytest.raises(ValueError, match="outside the PCA9685's range"):
        pca.prescale_for(5000.0)


@pytest.mark.parametrize("wheel", pca.WHEELS)
@pytest.mark.parametrize("duty", [1000, -1000])
def test_each_wheel_drives_its_own_channel_pair_in_its_direction(bus: FakeSMBus, chip: FakePCA9685,
                                                                  wheel: str, duty: int) -> None:
    motors = pca.Motors(pwm=pca.PCA9685(bus=bus))
    motors.set_duties([duty if w == wheel else 0 for w in pca.WHEELS])
    forward, reverse = VENDOR_PAIRS[wheel]
    driven, held = (forward, reverse) if duty > 0 else (reverse, forward)
    assert counts(chip, driven) == (0, 1000)
    assert counts(chip, held) == (0, 0)
    for other, (f, r) in VENDOR_PAIRS.items():
        if other != wheel:
            assert counts(chip, f) == counts(chip, r) == (0, 4095)  # braked
    assert chip.duties() == tuple(duty if w == wheel else 0 for w in pca.WHEELS)


def test_zero_brakes_with_both_channels_high(bus: FakeSMBus, chip: FakePCA9685) -> None:
    motors = pca.Motors(pwm=pca.PCA9685(bus=bus))
    motors.set_duties([2000, -2000, 2000, -2000])
    motors.brake()
    assert all(counts(chip, ch) == (0, 4095) for ch in range(8))
    assert motors.duties == chip.duties() == (0, 0, 0, 0)


def test_duties_are_clamped_to_4095(bus: FakeSMBus, chip: FakePCA9685) -> None:
    motors = pca.Motors(pwm=pca.PCA9685(bus=bus))
    assert motors.set_duties([5000, -9999, 4095.4, -4096]) == (4095, -4095, 4095, -4095)
    assert chip.duties() == (4095, -4095, 4095, -4095)
    assert counts(chip, 1) == (0, 4095) and counts(chip, 0) == (0, 0)


def test_the_four_motors_change_in_one_i2c_transaction(bus: FakeSMBus) -> None:
    motors = pca.Motors(pwm=pca.PCA9685(bus=bus))
    before = len(bus.writes)
    motors.set_duties([100, 200, 300, 400])
    assert len(bus.writes) == before + 1
    address, register, data = bus.writes[-1]
    assert (address, register, len(data)) == (pca.I2C_ADDRESS, pca.LED0_ON_L, 32)


@pytest.mark.parametrize(("angle_deg", "pulse_us", "count"), [(0.0, 500.0, 102), (90.0, 1500.0, 307), (180.0, 2500.0, 512)])
def test_pan_servo_pulse(bus: FakeSMBus, chip: FakePCA9685, angle_deg: float, pulse_us: float, count: int) -> None:
    assert pca.servo_pulse_us(angle_deg) == pulse_us
    pca.PanServo(pwm=pca.PCA9685(bus=bus)).point(angle_deg)
    # 50 Hz: 20 ms per 4096 counts, so 1500 us is 307.2 counts.
    assert counts(chip, pca.PAN_CHANNEL) == (0, count)
    assert chip.pulse_us(pca.PAN_CHANNEL) == pytest.approx(pulse_us, abs=4.0)


def test_a_pan_angle_outside_0_180_is_refused() -> None:
    with pytest.raises(ValueError, match="pan angle 200"):
        pca.servo_pulse_us(200.0)


def test_duty_decoding_inverts_the_pair_encoding() -> None:
    for duty in (-4095, -1, 0, 1, 4095):
        assert pca.duty_from_counts(*pca.pair_counts(duty)) == duty

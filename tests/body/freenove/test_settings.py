"""The car file: wheel tables (interpolation, inverse), round trip, one-line errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from actors.body.freenove.pca9685 import WHEELS
from actors.body.freenove.settings import (
    Calibration, CarSettings, SettingsError, WheelTable, Wiring, linear_table, load_settings, save_settings,
)

TABLE = WheelTable(forward=((600, 1.0), (2000, 9.0), (4000, 16.0)), reverse=((800, 2.0), (3000, 12.0)))


def test_speeds_between_points_are_interpolated() -> None:
    assert TABLE.duty(5.0) == 1300  # halfway from (600, 1.0) to (2000, 9.0)
    assert TABLE.duty(9.0) == 2000
    assert TABLE.duty(0.5) == 300  # below the first point: linear from (0, 0)
    assert TABLE.duty(0.0) == 0


def test_reverse_uses_its_own_points_and_the_sign() -> None:
    assert TABLE.duty(-7.0) == -1900  # halfway from (800, 2.0) to (3000, 12.0)
    assert TABLE.rad_s(-1900) == pytest.approx(-7.0)


def test_speeds_beyond_the_table_clamp_to_its_last_duty() -> None:
    assert TABLE.duty(40.0) == 4000
    assert TABLE.duty(-40.0) == -3000


def test_rad_s_inverts_duty() -> None:
    for speed in (-11.0, -3.3, 0.7, 4.2, 15.5):
        assert TABLE.rad_s(TABLE.duty(speed)) == pytest.approx(speed, abs=0.005)


def test_the_uncalibrated_table_is_proportional() -> None:
    table = linear_table(18.0)
    assert table.duty(9.0) == 2048 and table.duty(-18.0) == -4095


def test_calibration_maps_sides_to_the_four_wheels() -> None:
    wheels = {w: (TABLE if w.startswith("left") else linear_table(18.0)) for w in WHEELS}
    cal = Calibration(wheels=wheels)
    assert cal.duties(5.0, 9.0) == (1300, 1300, 2048, 2048)
    assert cal.side_speeds((1300, 1300, 2048, 2048)) == pytest.approx((5.0, 9.0), abs=0.01)


def test_the_car_file_round_trips(tmp_path: Path) -> None:
    settings = CarSettings(
        wiring=Wiring(rangers="pan", left_pins=(20, 21), imu="none", tape_level_high=False),
        calibration=Calibration(wheels={w: TABLE for w in WHEELS}, spin_gain=0.83),
    )
    path = tmp_path / "sub" / "car.json"
    save_settings(settings, path)
    assert load_settings(path) == settings


def test_every_key_is_optional(tmp_path: Path) -> None:
    path = tmp_path / "car.json"
    path.write_text('{"wiring": {"rangers": "pan"}}')
    assert load_settings(path) == CarSettings(wiring=Wiring(rangers="pan"))


@pytest.mark.parametrize(("content", "needle"), [
    ("{not json", "Expecting property name"),
    ('{"wheels": {}}', "unknown key wheels"),
    ('{"wiring": {"rangers": "two"}}', "wiring.rangers='two'"),
    ('{"wiring": {"left_pins": [5]}}', "wiring.left_pins=[5] must be 2 GPIO numbers"),
    ('{"wiring": {"pan_settle_s": "slow"}}', "wiring.pan_settle_s='slow' must be a float"),
    ('{"calibration": {"spin_gain": 7}}', "calibration.spin_gain=7.0"),
    ('{"calibration": {"wheels": {"left_front": {}}}}', "calibration.wheels.left_front.forward: must be a list"),
    ('{"calibration": {"wheels": {"left_front": {"forward": [[1, 1]], "reverse": [[1, 1]]}}}}',
     "calibration.wheels.left_rear is missing"),
])
def test_a_broken_car_file_is_one_line_naming_file_and_key(tmp_path: Path, content: str, needle: str) -> None:
    path = tmp_path / "car.json"
    path.write_text(content)
    with pytest.raises(SettingsError) as err:
        load_settings(path)
    message = str(err.value)
    assert message.startswith(f"{path}: ") and needle in message and "\n" not in message


def test_non_monotone_points_are_refused(tmp_path: Path) -> None:
    wheel = {"forward": [[1000, 5.0], [2000, 4.0]], "reverse": [[1000, 5.0]]}
    path = tmp_path / "car.json"
    path.write_text(json.dumps({"calibration": {"wheels": {w: wheel for w in WHEELS}}}))
    with pytest.raises(SettingsError, match=r"left_front\.forward: speeds \[5.0, 4.0\] must be positive and increase"):
        load_settings(path)


def test_a_missing_file_says_how_to_make_one(tmp_path: Path) -> None:
    with pytest.raises(SettingsError, match="run mp-calibrate"):
        load_settings(tmp_path / "nope.json")

"""mp-calibrate on the hardware double: it recovers the simulated car's true wheel tables."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from actors.body.freenove.calibrate import Calibrator, calibrate, main, side_table
from actors.body.freenove.fake import fake_parts
from actors.body.freenove.pca9685 import WHEELS
from actors.body.freenove.settings import Calibration, CarSettings, WheelTable, Wiring, load_settings, save_settings
from world.enums import wrap_deg
from tests.conftest import MAZE_1

# The simulated car's true wheels: a dead band, a knee, and a right side 7 % faster than the left.
LEFT = WheelTable(forward=((600, 1.0), (2000, 9.0), (4095, 16.0)), reverse=((600, 0.8), (2000, 8.5), (4095, 15.0)))
RIGHT = WheelTable(forward=((600, 1.07), (2000, 9.63), (4095, 17.12)), reverse=((600, 0.86), (2000, 9.1), (4095, 16.05)))
TRUE = Calibration(wheels={w: LEFT if w.startswith("left") else RIGHT for w in WHEELS})
FAST = ["--run-s", "0.3", "--settle-s", "0.05", "--spin-s", "0.4"]


def test_the_measured_tables_match_the_true_wheels_and_the_wiring_is_kept(tmp_path: Path) -> None:
    car = tmp_path / "car.json"
    save_settings(CarSettings(wiring=Wiring(left_pins=(20, 21)), calibration=TRUE), car)
    assert main(["--hardware", "fake", "--car", str(car), "--maze", str(MAZE_1), "--duties", "1000,3000", "--spin-duty", "3000", *FAST]) == 0
    measured = load_settings(car)
    assert measured.wiring == Wiring(left_pins=(20, 21))
    cal = measured.calibration
    for wheel in WHEELS:
        truth = TRUE.wheels[wheel]
        table = cal.wheels[wheel]
        assert [d for d, _ in table.forward] == [d for d, _ in table.reverse] == [1000, 3000]
        for duty, speed in table.forward:
            assert speed == pytest.approx(truth.rad_s(duty), rel=0.03), wheel
        for duty, speed in table.reverse:
            assert speed == pytest.approx(-truth.rad_s(-duty), rel=0.03), wheel
    assert cal.wheels["left_front"] == cal.wheels["left_rear"]  # a side's wheels cannot be told apart
    assert cal.spin_gain == pytest.approx(1.0, abs=0.05)  # the kinematic double does not slip


def test_without_imu_the_spin_angle_is_asked(maze_1: Any) -> None:
    even = Calibration(wheels={w: LEFT for w in WHEELS})
    parts, car = fake_parts(settings=CarSettings(wiring=Wiring(imu="none"), calibration=even),
                            world=maze_1, start_yaw_deg=90.0)
    asked: list[str] = []

    def ask(prompt: str) -> str:  # what a person watching the car would answer
        asked.append(prompt)
        return f"{wrap_deg(car.truth().yaw_deg - 90.0):.1f}"

    try:
        calibrator = Calibrator(parts=parts, settle_s=0.05, ask=ask)
        assert not calibrator.has_imu
        cal = calibrate(calibrator=calibrator, duties=[2000], run_s=0.3, spin_duty=2000, spin_s=0.4, report=lambda _: None)
    finally:
        parts.close()
    assert len(asked) == 1 and "degrees" in asked[0]
    assert cal.spin_gain == pytest.approx(1.0, abs=0.05)
    assert cal.wheels["right_rear"].forward[0][1] == pytest.approx(9.0, rel=0.03)


def test_side_table_keeps_points_that_moved_and_increase() -> None:
    points = [(3000, 12.0), (500, 0.05), (1000, 4.0), (2000, 3.9), (2500, 10.0)]
    assert side_table(points, "left forward") == ((1000, 4.0), (2500, 10.0), (3000, 12.0))
    with pytest.raises(ValueError, match="no duty moved the car left forward"):
        side_table([(300, 0.0), (400, 0.1)], "left forward")


def test_a_broken_car_file_is_one_line_and_status_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    car = tmp_path / "car.json"
    car.write_text(json.dumps({"wiring": {"imu": "gyro"}}))
    assert main(["--hardware", "fake", "--car", str(car), "--maze", str(MAZE_1)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"mp-calibrate: {car}: ") and "wiring.imu='gyro'" in err[0]


def test_the_spin_duty_must_be_a_measured_one(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as done:
        main(["--hardware", "fake", "--duties", "1000,3000", "--spin-duty", "2000"])
    assert done.value.code == 2 and "--spin-duty 2000 must be one of --duties" in capsys.readouterr().err

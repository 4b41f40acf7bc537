"""The yaw corrected from the side walls: a gyro's error is measured along straight walls."""

from __future__ import annotations

import math
import random

import pytest

from actors.controller.heading import WallHeading
from bridge.messages import Frame
from world.robot_model import FREENOVE_4WD

HALF_M = 0.195
"""A side reading at the centre of a corridor."""
WHEELS = (8.0, 8.0)


def drive_east(heading: WallHeading, *, gyro_error_deg: float, metres: float, start_s: float = 0.0,
               weave_deg: float = 0.0, sigma_m: float = 0.0, left_wall: bool = True,
               right_wall: bool = True, seed: int = 0) -> float:
    """Drive east along a straight corridor whose gyro reads gyro_error_deg too far left; the
    true heading weaves by weave_deg (a steering robot). Returns the robot time at the end."""
    rng = random.Random(seed)
    speed_m_s, _ = FREENOVE_4WD.body_twist(*WHEELS)
    dt = FREENOVE_4WD.control_period_s
    y_m = 0.02
    t_s, seq = start_s, 0
    while speed_m_s * (t_s - start_s) < metres:
        true_deg = weave_deg * math.sin(t_s)
        left = HALF_M - y_m + rng.gauss(0.0, sigma_m) if left_wall else None
        right = HALF_M + y_m + rng.gauss(0.0, sigma_m) if right_wall else None
        heading.correct(Frame(seq=seq, t_s=t_s, front_m=None, left_m=left, right_m=right,
                              yaw_deg=true_deg + gyro_error_deg, gate=False))
        heading.commanded(WHEELS)  # as the controller's tick: the answer acts until the next frame
        y_m += speed_m_s * dt * math.sin(math.radians(true_deg))
        t_s, seq = t_s + dt, seq + 1
    heading.correct(Frame(seq=seq, t_s=t_s, front_m=None, left_m=None, right_m=None, yaw_deg=gyro_error_deg,
                          gate=False))
    heading.commanded((0.0, 0.0))
    return t_s


@pytest.mark.parametrize(("error_deg", "weave_deg", "left", "right"), [
    (5.0, 0.0, True, True), (-4.0, 6.0, True, True), (3.0, 4.0, True, False), (-6.0, 4.0, False, True),
])
def test_the_gyro_error_is_measured_along_a_straight_wall(error_deg, weave_deg, left, right) -> None:
    heading = WallHeading(model=FREENOVE_4WD)
    t_s = drive_east(heading, gyro_error_deg=error_deg, metres=0.8, weave_deg=weave_deg, left_wall=left,
                     right_wall=right)
    drive_east(heading, gyro_error_deg=error_deg, metres=0.8, start_s=t_s + 1.0, weave_deg=weave_deg,
               left_wall=left, right_wall=right)
    assert heading.offset_deg == pytest.approx(error_deg, abs=0.3)
    frame = Frame(seq=0, t_s=100.0, front_m=None, left_m=None, right_m=None, yaw_deg=error_deg, gate=False)
    assert heading.correct(frame).yaw_deg == pytest.approx(0.0, abs=0.3)


def test_noisy_readings_move_the_estimate_by_what_they_tell() -> None:
    heading = WallHeading(model=FREENOVE_4WD)
    t_s = 0.0
    for k in range(4):
        t_s = drive_east(heading, gyro_error_deg=2.0, metres=0.8, start_s=t_s + 1.0, sigma_m=0.004, seed=k)
    assert heading.offset_deg == pytest.approx(2.0, abs=0.7)


def test_a_short_stretch_or_a_spin_in_place_tells_nothing() -> None:
    heading = WallHeading(model=FREENOVE_4WD)
    drive_east(heading, gyro_error_deg=5.0, metres=0.2)
    assert heading.offset_deg == 0.0
    heading.commanded((-2.0, 2.0))
    for k in range(40):
        heading.correct(Frame(seq=k, t_s=10.0 + 0.05 * k, front_m=None, left_m=0.19 + 0.001 * k, right_m=0.2,
                              yaw_deg=3.0 * k, gate=False))
    assert heading.offset_deg == 0.0

"""The controller's prediction across the one period of actuation latency."""

from __future__ import annotations

import math

import pytest

from world.robot_model import FREENOVE_4WD
from actors.controller.latency import LatencyPredictor
from bridge.messages import Frame

FRAME = Frame(seq=7, t_s=3.5, front_m=0.30, left_m=0.12, right_m=None, yaw_deg=359.0, gate=False)


def test_with_the_wheels_off_the_prediction_is_the_frame() -> None:
    assert LatencyPredictor(model=FREENOVE_4WD).predict(FRAME) == FRAME


def test_a_spin_acting_turns_the_predicted_yaw_by_one_period_of_it() -> None:
    predictor = LatencyPredictor(model=FREENOVE_4WD)
    predictor.answered(FREENOVE_4WD.wheels_for_twist(0.0, 1.0))  # 1 rad/s counter-clockwise
    predicted = predictor.predict(FRAME)
    turned_deg = math.degrees(1.0 * FREENOVE_4WD.control_period_s)
    assert predicted.yaw_deg == pytest.approx((359.0 + turned_deg) % 360.0)
    assert (predicted.front_m, predicted.left_m, predicted.right_m) == (0.30, 0.12, None)
    assert (predicted.seq, predicted.t_s, predicted.gate) == (7, 3.5, False)


def test_driving_acting_brings_the_front_wall_closer_and_never_below_zero() -> None:
    predictor = LatencyPredictor(model=FREENOVE_4WD)
    predictor.answered((10.0, 10.0))
    step_m = FREENOVE_4WD.linear_speed_m_s(10.0) * FREENOVE_4WD.control_period_s
    assert predictor.predict(FRAME).front_m == pytest.approx(0.30 - step_m)
    near = Frame(seq=8, t_s=3.55, front_m=step_m / 2, left_m=None, right_m=None, yaw_deg=0.0, gate=False)
    assert predictor.predict(near).front_m == 0.0
    open_ahead = Frame(seq=9, t_s=3.6, front_m=None, left_m=None, right_m=None, yaw_deg=0.0, gate=False)
    assert predictor.predict(open_ahead).front_m is None


def test_the_controller_predicts_with_the_answer_it_gave_last() -> None:
    from actors.controller.core import Controller
    from bridge.messages import ControllerConfig

    ctl = Controller(config=ControllerConfig())
    first = ctl.step(FRAME)
    assert ctl.latency.acting == first

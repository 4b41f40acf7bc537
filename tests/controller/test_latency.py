"""The controller's prediction across the one period of actuation latency."""

from __future__ import annotations

import math

import msgspec
import pytest

from world.robot_model import FREENOVE_4WD
from actors.controller.latency import LatencyPredictor
from bridge.messages import NO_COMMAND, Frame

FRAME = Frame(seq=7, t_s=3.5, front_m=0.30, left_m=0.12, right_m=None, yaw_deg=359.0, gate=False)


def test_with_the_wheels_off_the_prediction_is_the_frame() -> None:
    assert LatencyPredictor(model=FREENOVE_4WD).predict(FRAME) == FRAME


def test_a_spin_acting_turns_the_predicted_yaw_by_one_period_of_it() -> None:
    predictor = LatencyPredictor(model=FREENOVE_4WD)
    predictor.answered(6, FREENOVE_4WD.wheels_for_twist(0.0, 1.0))  # 1 rad/s counter-clockwise
    predicted = predictor.predict(FRAME)
    turned_deg = math.degrees(1.0 * FREENOVE_4WD.control_period_s)
    assert predicted.yaw_deg == pytest.approx((359.0 + turned_deg) % 360.0)
    assert (predicted.front_m, predicted.left_m, predicted.right_m) == (0.30, 0.12, None)
    assert (predicted.seq, predicted.t_s, predicted.gate) == (7, 3.5, False)


def test_driving_acting_brings_the_front_wall_closer_and_never_below_zero() -> None:
    predictor = LatencyPredictor(model=FREENOVE_4WD)
    predictor.answered(6, (10.0, 10.0))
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


# --- a real-time body over a slow link: Frame.acting_seq -------------------------------------

SPIN = FREENOVE_4WD.wheels_for_twist(0.0, 1.0)
SPIN_DEG = math.degrees(1.0 * FREENOVE_4WD.control_period_s)


def fed(predictor: LatencyPredictor, *, frames: range, lag: int) -> Frame:
    """Frames of a body whose wheels follow the answer to the frame lag + 1 before each, every
    one answered with a spin; the last frame's prediction."""
    predicted = FRAME
    for seq in frames:
        predicted = predictor.predict(msgspec.structs.replace(FRAME, seq=seq, acting_seq=seq - 1 - lag))
        predictor.answered(seq, SPIN)
    return predicted


def test_the_answers_on_their_way_turn_the_prediction_too() -> None:
    predictor = LatencyPredictor(model=FREENOVE_4WD)
    predicted = fed(predictor, frames=range(10, 30), lag=2)
    assert predictor.lag_frames == 2
    # the acting spin for a period, then the two on their way, before the answer to this frame
    assert predicted.yaw_deg == pytest.approx((FRAME.yaw_deg + 3 * SPIN_DEG) % 360.0)


def test_a_command_held_up_once_does_not_change_the_lag() -> None:
    predictor = LatencyPredictor(model=FREENOVE_4WD)
    fed(predictor, frames=range(10, 30), lag=2)
    held = predictor.predict(msgspec.structs.replace(FRAME, seq=30, acting_seq=21))  # 8 on their way
    assert predictor.lag_frames == 2
    assert held.yaw_deg == pytest.approx((FRAME.yaw_deg + 3 * SPIN_DEG) % 360.0)


def test_a_body_standing_for_want_of_a_command_moves_only_with_the_newest_answers() -> None:
    predictor = LatencyPredictor(model=FREENOVE_4WD)
    fed(predictor, frames=range(10, 30), lag=1)
    standing = predictor.predict(msgspec.structs.replace(FRAME, seq=30, acting_seq=NO_COMMAND, front_m=0.30))
    assert predictor.acting == (0.0, 0.0)
    assert standing.yaw_deg == pytest.approx((FRAME.yaw_deg + 1 * SPIN_DEG) % 360.0)


def test_a_lockstep_frame_has_no_lag() -> None:
    predictor = LatencyPredictor(model=FREENOVE_4WD)
    for seq in range(10, 30):
        predictor.predict(msgspec.structs.replace(FRAME, seq=seq))
        predictor.answered(seq, SPIN)
    assert predictor.lag_frames == 0
    assert predictor.predict(FRAME).yaw_deg == pytest.approx((FRAME.yaw_deg + SPIN_DEG) % 360.0)

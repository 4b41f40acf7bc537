"""The motion primitives against a fake body: rotation, pauses, junction time, balancing."""

from __future__ import annotations

import math

import msgspec
import pytest

from world.robot_model import FREENOVE_4WD
from world.enums import Compass, angle_diff_deg
from actors.controller.motion import Motion
from bridge.messages import NO_COMMAND, ControllerConfig, Frame
from controller_helpers import FakeBody

N, S, E, W = Compass.NORTH, Compass.SOUTH, Compass.EAST, Compass.WEST
CFG = ControllerConfig(speed=10.0, rot_speed=2.0)
CORRIDOR = (None, 0.195, 0.195)


def perform(body: FakeBody, make, config: ControllerConfig = CFG):
    """Drive a primitive to its end: (its return value, the wheel commands it sent)."""
    motion = Motion(model=FREENOVE_4WD, config=config, frame=body.frame())
    gen = make(motion)
    sent = []
    try:
        wheels = next(gen)
        while True:
            sent.append(wheels)
            body.apply(*wheels)
            wheels = gen.send(body.frame())
    except StopIteration as stop:
        return stop.value, sent


@pytest.mark.parametrize(("yaw", "target", "ccw"), [
    (90.0, W, True), (90.0, E, False), (-170.0, W, False), (170.0, S, True), (0.0, S, False),
])
def test_rotate_takes_the_shortest_way_and_lands_within_tolerance(yaw, target, ccw) -> None:
    body = FakeBody(readings=lambda b: CORRIDOR, yaw_deg=yaw)
    ok, sent = perform(body, lambda m: m.rotate_to(target))
    assert ok
    left, right = sent[0]
    assert (right > left) == ccw and left == pytest.approx(-right)  # spin in place
    assert abs(angle_diff_deg(target.value, body.yaw_deg)) <= 0.8
    assert abs(left) == pytest.approx(2.0)  # rot_speed, far from the target


def test_rotate_settles_half_a_second_in_robot_time() -> None:
    body = FakeBody(readings=lambda b: CORRIDOR, yaw_deg=90.0)
    _, sent = perform(body, lambda m: m.rotate_to(E))
    assert sent[-10:] == [(0.0, 0.0)] * 10 and sent[-11] != (0.0, 0.0)


@pytest.mark.parametrize("yaw", [179.0, -179.0, 180.0])
def test_rotate_already_there_needs_nothing(yaw) -> None:
    body = FakeBody(readings=lambda b: CORRIDOR, yaw_deg=yaw)
    assert perform(body, lambda m: m.rotate_to(W)) == (True, [])


class KickedBody(FakeBody):
    """Knocked 3 degrees off each of the first ``kicks`` times the wheels stop after a spin."""

    def __init__(self, kicks: int) -> None:
        super().__init__(readings=lambda b: CORRIDOR, yaw_deg=90.0)
        self.kicks, self._spinning = kicks, False

    def apply(self, left_rad_s: float, right_rad_s: float) -> None:
        super().apply(left_rad_s, right_rad_s)
        if left_rad_s or right_rad_s:
            self._spinning = True
        elif self._spinning and self.kicks:
            self._spinning, self.kicks = False, self.kicks - 1
            self.yaw_deg += 3.0


def test_rotate_corrects_an_attempt_that_ends_off_target() -> None:
    body = KickedBody(kicks=1)
    ok, sent = perform(body, lambda m: m.rotate_to(E))
    spins = [i for i in range(1, len(sent)) if sent[i] != (0.0, 0.0) and sent[i - 1] == (0.0, 0.0)]
    assert ok and len(spins) == 1  # a second, corrective spin after the first settle
    assert abs(body.yaw_deg) <= 2.0


def test_rotate_succeeds_on_the_last_attempt() -> None:
    body = KickedBody(kicks=2)
    ok, _ = perform(body, lambda m: m.rotate_to(E), ControllerConfig(max_rot_attempts=3))
    assert ok


def test_rotate_fails_once_every_attempt_failed() -> None:
    body = KickedBody(kicks=3)
    assert perform(body, lambda m: m.rotate_to(E), ControllerConfig(max_rot_attempts=3))[0] is False
    stuck = FakeBody(readings=lambda b: CORRIDOR, spin_gain=0.0)
    ok, sent = perform(stuck, lambda m: m.rotate_to(E), ControllerConfig(max_rot_attempts=2))
    assert ok is False and stuck.t_s < 20.0  # each attempt gives up in bounded robot time


class StickyPredictedBody(FakeBody):
    """A body one period behind its commands (the actuation latency) whose frames show the yaw
    that period ahead, as the controller's latency prediction does; wheels under 1.9 rad/s do
    not turn it (the motors' dead band)."""

    def __init__(self, yaw_deg: float) -> None:
        super().__init__(readings=lambda b: CORRIDOR, yaw_deg=yaw_deg)
        self._pending = (0.0, 0.0)

    def apply(self, left_rad_s: float, right_rad_s: float) -> None:
        acting, self._pending = self._pending, (left_rad_s, right_rad_s)
        if min(abs(acting[0]), abs(acting[1])) < 1.9:
            acting = (0.0, 0.0)
        super().apply(*acting)

    def frame(self) -> Frame:
        ahead_deg = math.degrees(FREENOVE_4WD.body_twist(*self._pending)[1] * FREENOVE_4WD.control_period_s)
        return msgspec.structs.replace(super().frame(), yaw_deg=self.yaw_deg + ahead_deg)


def test_a_short_spin_that_never_broke_away_counts_as_stalled() -> None:
    body = StickyPredictedBody(yaw_deg=2.09)  # the slow spin's one period is predicted on target
    ok, _ = perform(body, lambda m: m.rotate_to(E), ControllerConfig(max_rot_attempts=4))
    assert ok and abs(body.yaw_deg) <= 2.0


class PullingBody(FakeBody):
    """Its right wheels run slower than its left: driving, it turns clockwise by pull_rad_per_m
    of yaw per metre (forward or back), on top of what it is commanded."""

    def __init__(self, pull_rad_per_m: float) -> None:
        super().__init__(readings=lambda b: (None, None, None), yaw_deg=0.0)
        self.pull_rad_per_m = pull_rad_per_m

    def apply(self, left_rad_s: float, right_rad_s: float) -> None:
        before_m = self.travelled_m
        super().apply(left_rad_s, right_rad_s)
        self.yaw_deg -= math.degrees(self.pull_rad_per_m * (self.travelled_m - before_m))


@pytest.mark.parametrize("speed", [8.0, -8.0])
def test_the_wheel_trim_learns_the_wheels_pull_and_holds_the_heading(speed) -> None:
    def heading_error_deg(trim: bool) -> float:
        body = PullingBody(pull_rad_per_m=1.0)
        motion = Motion(model=FREENOVE_4WD, config=ControllerConfig(wheel_trim=trim), frame=body.frame())
        for _ in range(400):  # 20 s, 5.4 m
            body.apply(*motion.drive_wheels(E, speed, centring=False))
            motion.frame = body.frame()
        return abs(angle_diff_deg(E.value, body.yaw_deg))

    assert heading_error_deg(trim=False) > 5.0  # proportional steering alone is pulled off
    assert heading_error_deg(trim=True) < 0.5


def test_stop_pauses_two_tenths_of_robot_time() -> None:
    body = FakeBody(readings=lambda b: CORRIDOR)
    _, sent = perform(body, lambda m: m.stop())
    assert sent == [(0.0, 0.0)] * 4 and body.t_s == pytest.approx(0.2)


def test_run_holds_heading_and_centres() -> None:
    body = FakeBody(readings=lambda b: CORRIDOR, yaw_deg=90.0)
    _, sent = perform(body, lambda m: m.run(N))
    assert sent == [pytest.approx((10.0, 10.0))]
    left, right = perform(FakeBody(readings=lambda b: CORRIDOR, yaw_deg=92.0), lambda m: m.run(N))[1][0]
    assert left > right  # turned left of north: steer right
    left, right = perform(FakeBody(readings=lambda b: (None, 0.25, 0.14)), lambda m: m.run(N))[1][0]
    assert right > left  # right of the centre line: steer left
    left, right = perform(FakeBody(readings=lambda b: (None, None, 0.10)), lambda m: m.run(N))[1][0]
    assert left == pytest.approx(right)  # one side open: heading only


@pytest.mark.parametrize(("speed", "distance"), [(10.0, 0.235), (5.0, 0.235), (8.0, 0.30)])
def test_go_to_junction_drives_the_junction_distance(speed, distance) -> None:
    config = ControllerConfig(speed=speed, junction_distance_m=distance)
    body = FakeBody(readings=lambda b: (None, None, 0.195))
    motion = Motion(model=FREENOVE_4WD, config=config, frame=body.frame())
    assert motion.junction_time_s == pytest.approx(distance / (speed * FREENOVE_4WD.wheel_radius_m))
    _, sent = perform(body, lambda m: m.go_to_junction(N), config)
    step_m = FREENOVE_4WD.linear_speed_m_s(speed) * FREENOVE_4WD.control_period_s
    # seen on average half a period after the wall's end: that much less to drive
    assert distance - step_m / 2 <= body.travelled_m < distance + step_m / 2
    assert sent[-10:] == [(0.0, 0.0)] * 10  # the 0.5 s settle at the centre


@pytest.mark.parametrize(("yaw", "opened", "sign"), [
    (85.0, "right", +1), (95.0, "right", -1), (95.0, "left", +1), (85.0, "left", -1), (90.0, "left", 0),
])
def test_junction_time_allows_for_a_slanted_side_ray(yaw, opened, sign) -> None:
    """Yawed toward the opening, the side ray points backward: the opening is seen late."""
    wall = dict(left_m=0.195, right_m=0.195)
    before = Frame(seq=0, t_s=0.0, front_m=None, yaw_deg=yaw, **wall)
    now = Frame(seq=1, t_s=0.05, front_m=None, yaw_deg=yaw, **{**wall, f"{opened}_m": None})
    motion = Motion(model=FREENOVE_4WD, config=CFG, frame=now)
    motion.previous = before
    half_period_m = FREENOVE_4WD.linear_speed_m_s(CFG.speed) * FREENOVE_4WD.control_period_s / 2
    slant_m = 0.195 * math.sin(math.radians(5.0))
    assert motion.detection_lead_m() == pytest.approx(half_period_m + sign * slant_m)


def test_go_to_junction_stops_when_the_front_closes_in() -> None:
    body = FakeBody(readings=lambda b: (0.30 - b.travelled_m, None, 0.195))
    perform(body, lambda m: m.go_to_junction(N))
    assert 0.10 <= body.travelled_m < 0.10 + 0.017


def test_balance_faces_the_close_wall_backs_to_the_centre_and_turns_back() -> None:
    # robot facing north, a west wall 0.11 m from its centre: facing it the front reads 0.01 m,
    # under the sensor window (None)
    def readings(b: FakeBody):
        wall_m = 0.11 - (b.travelled_m if Compass.nearest(b.yaw_deg) is W else 0.0)
        front = wall_m - 0.10
        if Compass.nearest(b.yaw_deg) is W:
            return (front if front >= 0.03 else None), 0.3, 0.3
        return None, wall_m - 0.04, 0.6 - wall_m
    body = FakeBody(readings=readings, yaw_deg=90.0)
    ok, _ = perform(body, lambda m: m.balance())
    assert ok
    assert abs(angle_diff_deg(90.0, body.yaw_deg)) <= 2.0
    backed_m = -body.travelled_m
    assert 0.125 <= backed_m < 0.125 + 0.017  # until the front reads 0.235 - 0.10 m


def test_balance_backs_a_bounded_distance_when_the_front_never_reads() -> None:
    body = FakeBody(readings=lambda b: (None, 0.07, 0.3) if Compass.nearest(b.yaw_deg) is N
                    else (None, 0.3, 0.3))
    ok, _ = perform(body, lambda m: m.balance())
    assert ok and -body.travelled_m == pytest.approx(0.235, abs=0.02)


class StandingBody(FakeBody):
    """A real-time body over a link that holds the commands up from ``start_s`` for ``stand_s``:
    it stands meanwhile, its wheels stopped, and its frames say so (Frame.acting_seq)."""

    def __init__(self, *, start_s: float, stand_s: float, **kw) -> None:
        super().__init__(**kw)
        self.start_s, self.stand_s = start_s, stand_s

    def standing(self) -> bool:
        return self.start_s <= self.t_s < self.start_s + self.stand_s

    def frame(self) -> Frame:
        # a FakeBody applies the answer to each frame at once: its wheels follow that answer
        acting = NO_COMMAND if self.standing() else self.seq
        return msgspec.structs.replace(super().frame(), acting_seq=acting)

    def apply(self, left_rad_s: float, right_rad_s: float) -> None:
        super().apply(*((0.0, 0.0) if self.standing() else (left_rad_s, right_rad_s)))


def test_a_body_standing_for_want_of_a_command_is_not_a_blocked_spin() -> None:
    body = StandingBody(start_s=0.3, stand_s=0.8, readings=lambda b: CORRIDOR, yaw_deg=90.0)
    ok, sent = perform(body, lambda m: m.rotate_to(E))
    spins = [i for i in range(1, len(sent)) if sent[i] != (0.0, 0.0) and sent[i - 1] == (0.0, 0.0)]
    assert ok and spins == []  # one spin, on through the stand, to the target
    assert abs(angle_diff_deg(0.0, body.yaw_deg)) <= 0.8


def test_go_to_junction_counts_no_time_the_body_stood() -> None:
    config = ControllerConfig(speed=10.0, junction_distance_m=0.235)
    body = StandingBody(start_s=0.2, stand_s=0.4, readings=lambda b: (None, None, 0.195))
    perform(body, lambda m: m.go_to_junction(N), config)
    step_m = FREENOVE_4WD.linear_speed_m_s(10.0) * FREENOVE_4WD.control_period_s
    assert 0.235 - step_m / 2 <= body.travelled_m < 0.235 + step_m / 2

"""The motion primitives (SPEC §5, report §4.6–4.8) as generators driven by body frames.

Each primitive yields wheel speeds (left, right in rad/s) and receives the next frame; robot time
comes only from ``Frame.t_s``, so a pause costs no wall-clock time in simulation. ``Motion.frame``
is always the newest frame, which the controller senses at the start of its next cycle.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Generator

from world.robot_model import RobotModel, Wheels
from bridge.logs import TRACE
from bridge.messages import NO_COMMAND, ControllerConfig, Frame
from actors.controller.latency import LatencyPredictor
from world.enums import Compass, angle_diff_deg

log = logging.getLogger("controller")

STOP: Wheels = (0.0, 0.0)

STOP_PAUSE_S = 0.2
"""Settle pause after a STOP."""
SETTLE_PAUSE_S = 0.5
"""Settle pause after each rotation attempt and at a junction centre."""
ROT_STOP_DEG = 0.8
"""A rotation attempt stops within this error."""
ROT_ACCEPT_DEG = 2.0
"""After settling, a rotation is accepted within this error."""
ROT_SLOW_DEG = 6.0
"""Under this error the spin slows down so as not to overshoot."""
ROT_SLOW_FRACTION = 0.5
"""Top spin rate near the target, as a fraction of the rot_speed rate."""
HEADING_GAIN_PER_S = 2.0
"""Yaw rate (rad/s) commanded per radian of heading error while running."""
CENTRING_DEG_PER_M = 200.0
"""Heading offset (degrees) per metre off the corridor centre, when both side walls are seen."""
CENTRING_MAX_DEG = 10.0
"""The largest heading offset the centring asks for."""
MAX_YAW_RATE_RAD_S = 1.0
"""The largest yaw rate the heading controller commands while driving."""
TRIM_GAIN_PER_M2 = 4.0
"""Wheel trim (rad of yaw per metre driven) learnt per radian of heading error per metre: slow
beside the proportional steering (about 7 per metre at speed 8), so that it learns the wheels'
lasting pull and leaves the corridor centring alone."""
TRIM_MAX_RAD_PER_M = 1.5
"""The largest trim: two wheels of +8 % against two of -8 % pull by about 1.2 rad per metre."""
TRIM_LEARN_DEG = 15.0
"""The trim learns only while the heading error is under this (a pull of 1.2 rad/m leaves 9 deg
to proportional steering at speed 8; a larger error is a kick, not the wheels)."""
STALL_BOOST = 0.5
"""After each stalled spin attempt the slowest spin rate rises by this share of the full rate."""
SPIN_STALL_S = 0.5
SPIN_STALL_DEG = 0.05
"""A spin whose yaw moved less than this over SPIN_STALL_S is blocked (a wall, slipping wheels):
the attempt ends there, so that a contact never lasts more than a touch."""


class Motion:
    """RUN, STOP, ROTATE, GO_TO_JUNCTION and BALANCE for one robot model and configuration."""

    def __init__(self, *, model: RobotModel, config: ControllerConfig, frame: Frame,
                 latency: LatencyPredictor | None = None) -> None:
        self.model = model
        self.config = config
        self.latency = latency
        """The controller's prediction, for the link's lag (None: no lag, as in lockstep)."""
        self.frame = frame
        self.previous = frame
        """The frame before ``frame`` (where a side that just opened was still a wall)."""
        self.trim_rad_per_m = 0.0
        """The yaw rate per unit of forward speed that the wheels' unequal gains pull by, learnt
        while driving (config.wheel_trim) and taken off the steering."""

    # --- building blocks -------------------------------------------------------------

    def tick(self, wheels: Wheels) -> Generator[Wheels, Frame, Frame]:
        """Command wheels for one control period; the next frame becomes ``self.frame``."""
        self.previous = self.frame
        self.frame = yield wheels
        return self.frame

    def pause(self, duration_s: float) -> Generator[Wheels, Frame, None]:
        """Wheels off for duration_s of robot time (at least one period)."""
        t0 = self.frame.t_s
        yield from self.tick(STOP)
        while self.frame.t_s - t0 < duration_s - 1e-6:
            yield from self.tick(STOP)

    def drive_wheels(self, heading: Compass, speed_rad_s: float, *, centring: bool = True) -> Wheels:
        """Wheel speeds that hold the compass heading and steer to the corridor centre line when
        both side walls are seen (so that no BALANCE is ever needed on a kinematic body)."""
        frame = self.frame
        target_deg = heading.value
        offset_m = self._offset_right_m() if centring else None
        if offset_m is not None:
            target_deg += max(-CENTRING_MAX_DEG, min(CENTRING_MAX_DEG, CENTRING_DEG_PER_M * offset_m))
        err_rad = math.radians(angle_diff_deg(target_deg, frame.yaw_deg))
        speed_m_s = self.model.linear_speed_m_s(speed_rad_s)
        yaw_rate = HEADING_GAIN_PER_S * err_rad
        if self.config.wheel_trim:
            if abs(math.degrees(err_rad)) < TRIM_LEARN_DEG:
                # the pull reverses with the speed: so does what an error says of it
                learnt = TRIM_GAIN_PER_M2 * err_rad * speed_m_s * self.model.control_period_s
                self.trim_rad_per_m = max(-TRIM_MAX_RAD_PER_M, min(TRIM_MAX_RAD_PER_M, self.trim_rad_per_m + learnt))
            yaw_rate += self.trim_rad_per_m * speed_m_s
        yaw_rate = max(-MAX_YAW_RATE_RAD_S, min(MAX_YAW_RATE_RAD_S, yaw_rate))
        return self.model.wheels_for_twist(speed_m_s, yaw_rate)

    def _offset_right_m(self) -> float | None:
        """How far right of the corridor centre line the robot is, when both side walls are
        seen. Never from one wall alone: steering while passing an opening slants the side rays,
        and a slanted ray can catch a far post and fake a junction."""
        left, right = self.frame.left_m, self.frame.right_m
        if left is None or right is None:
            return None
        return (left - right) / 2.0

    @property
    def lag_frames(self) -> int:
        """The answers on their way to the body when it takes a frame (0 in lockstep)."""
        return 0 if self.latency is None else self.latency.lag_frames

    @property
    def junction_time_s(self) -> float:
        """Time to cover junction_distance_m at the configured speed (report §4.6)."""
        return self.config.junction_distance_m / self.model.linear_speed_m_s(self.config.speed)

    def detection_lead_m(self) -> float:
        """How far past the wall's end the robot already is when a side opening is first seen:
        half a period of travel on average, plus the frames that confirmed the opening
        (actors.controller.echoes), plus (or minus) where a ray slanted by the heading error met
        the wall line, from the last reading of the side that opened, plus how far the back edge
        of a wide beam still heard the wall."""
        prev, frame = self.previous, self.frame
        rel = math.radians(angle_diff_deg(frame.yaw_deg, Compass.nearest(frame.yaw_deg).value))
        beam = math.tan(math.radians(self.config.beam_half_angle_deg))
        leads = []
        if frame.left_m is None and prev.left_m is not None:
            leads.append(prev.left_m * (math.sin(rel) + beam))
        if frame.right_m is None and prev.right_m is not None:
            leads.append(prev.right_m * (beam - math.sin(rel)))
        slant_m = sum(leads) / len(leads) if leads else 0.0
        speed_m_s = self.model.linear_speed_m_s(self.config.speed)
        half_period_m = speed_m_s * self.model.control_period_s / 2
        confirming_m = speed_m_s * self.model.control_period_s * (self.config.confirm_frames - 1)
        return slant_m + half_period_m + confirming_m

    # --- primitives --------------------------------------------------------------------

    def run(self, heading: Compass) -> Generator[Wheels, Frame, None]:
        """RUN: one control period forward at speed, holding the heading."""
        yield from self.tick(self.drive_wheels(heading, self.config.speed))

    def stop(self) -> Generator[Wheels, Frame, None]:
        """STOP: wheels off and the short settle pause, long enough to confirm an opening."""
        yield from self.pause(max(STOP_PAUSE_S, self.config.confirm_frames * self.model.control_period_s))

    def go_to_junction(self, heading: Compass) -> Generator[Wheels, Frame, None]:
        """GO_TO_JUNCTION: drive on for the junction time or until the front is under safe_dist,
        then stop and settle at the junction centre. The time is cut by how late the opening was
        seen (``detection_lead_m``), so that the robot's centre ends at the junction centre."""
        speed_m_s = self.model.linear_speed_m_s(self.config.speed)
        period_s = self.model.control_period_s
        t0 = self.frame.t_s
        duration_s = self.junction_time_s - self.detection_lead_m() / speed_m_s
        stopped_s = 0.0
        # Driving time only: not the periods the body stood for want of a command, and less the
        # periods the answers still on their way will drive on for (a slow link).
        while self.frame.t_s - t0 - stopped_s + self.lag_frames * period_s < duration_s:
            front = self.frame.front_m
            if front is not None and front < self.config.safe_dist:
                log.log(TRACE, "junction: front %.3f m under safe_dist", front)
                break
            yield from self.tick(self.drive_wheels(heading, self.config.speed))
            if self.previous.acting_seq == NO_COMMAND:
                stopped_s += self.frame.t_s - self.previous.t_s
        yield from self.pause(SETTLE_PAUSE_S)

    def rotate_to(self, target: Compass) -> Generator[Wheels, Frame, bool]:
        """ROTATE: spin in place the shortest way to the target heading; stop within ±0.8°,
        settle, accept within ±2°, else try again; False once max_rot_attempts all failed."""
        cfg = self.config
        full_rate = abs(self.model.body_twist(-cfg.rot_speed, cfg.rot_speed)[1])
        period_s = self.model.control_period_s
        stalls = 0
        for attempt in range(1, cfg.max_rot_attempts + 1):
            # after a stall the slow spin is too slow for the motors (their dead band): spin harder,
            # and stop within half a period's turn
            floor_rate = min(1.0, STALL_BOOST * stalls) * full_rate
            stop_deg = max(ROT_STOP_DEG, math.degrees(floor_rate * period_s) / 2.0)
            err = angle_diff_deg(target.value, self.frame.yaw_deg)
            if abs(err) <= ROT_ACCEPT_DEG:
                return True
            direction = 1.0 if err > 0 else -1.0
            log.log(TRACE, "rotation to %s, attempt %d: from %.2f deg, %.2f deg %s", target.name,
                    attempt, self.frame.yaw_deg, abs(err),
                    "counter-clockwise" if err > 0 else "clockwise")
            deadline_s = self.frame.t_s + 2.0 * math.radians(abs(err)) / full_rate + 2.0
            moved = (self.frame.t_s, self.frame.yaw_deg)
            start_deg, blocked = self.frame.yaw_deg, False
            while abs(err) > stop_deg and self.frame.t_s < deadline_s:
                if abs(err) > ROT_SLOW_DEG:
                    rate = direction * full_rate
                else:
                    rate = math.copysign(max(floor_rate, min(ROT_SLOW_FRACTION * full_rate,
                                                             math.radians(abs(err)) / period_s)), err)
                yield from self.tick(self.model.wheels_for_twist(0.0, rate))
                err = angle_diff_deg(target.value, self.frame.yaw_deg)
                if (abs(angle_diff_deg(self.frame.yaw_deg, moved[1])) >= SPIN_STALL_DEG
                        or self.previous.acting_seq == NO_COMMAND):  # the body stood: not blocked
                    moved = (self.frame.t_s, self.frame.yaw_deg)
                elif self.frame.t_s - moved[0] >= SPIN_STALL_S - 1e-6:
                    log.debug("rotation to %s blocked at %.2f deg (attempt %d)", target.name,
                              self.frame.yaw_deg, attempt)
                    blocked = True
                    break
            yield from self.pause(SETTLE_PAUSE_S)
            if blocked or abs(angle_diff_deg(self.frame.yaw_deg, start_deg)) < ROT_STOP_DEG:
                # blocked, or a short spin stopped on its predicted yaw before the wheels broke away
                stalls += 1
            err = angle_diff_deg(target.value, self.frame.yaw_deg)
            if abs(err) <= ROT_ACCEPT_DEG:
                log.log(TRACE, "rotation to %s done: yaw %.2f deg", target.name, self.frame.yaw_deg)
                return True
            log.debug("rotation to %s off by %.2f deg after attempt %d", target.name, err, attempt)
        return False

    def balance(self) -> Generator[Wheels, Frame, bool]:
        """BALANCE (the report's trivial balancing): face the wall that is too close, back away
        until the front reads the centre distance, turn back. False if a rotation failed."""
        frame = self.frame
        heading = Compass.nearest(frame.yaw_deg)
        left, right = frame.left_m, frame.right_m
        wall = heading.left if left is not None and (right is None or left <= right) else heading.right
        log.debug("balancing: facing the %s wall", wall.name)
        if not (yield from self.rotate_to(wall)):
            return False
        centre_m = self.config.junction_distance_m - self.model.sensor("front").x_m
        speed = self.config.speed
        speed_m_s = self.model.linear_speed_m_s(speed)
        deadline_s = self.frame.t_s + self.config.junction_distance_m / speed_m_s
        # None here means under the sensor's window (the wall is right there), so keep backing
        while (((front := self.frame.front_m) is None or front < centre_m)
               and self.frame.t_s < deadline_s):
            yield from self.tick(self.drive_wheels(wall, -speed, centring=False))
        yield from self.pause(STOP_PAUSE_S)
        log.debug("balancing: front %s m, turning back to %s", self.frame.front_m, heading.name)
        return (yield from self.rotate_to(heading))

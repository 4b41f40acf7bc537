"""``mp-calibrate``: measure the car's wheel tables and spin gain, write them to the car file.

Place the car facing a wall 1-1.5 m away, with half a metre free behind it. For each duty it
drives forward for ``--run-s`` (the front sensor ranges the wall before and after: a known
distance), then back the same way; an MPU6050, if fitted, also measures the drift, which splits
the speed between the left and right wheels. Then it spins in place for ``--spin-s`` and
measures the angle (the gyro, or you type what you saw): the spin gain for cars without IMU.
The two wheels of a side share the ground and cannot be told apart without encoders, so both
get the side's table; the car file keeps every wheel's own table for hand trimming.

    mp-calibrate                       # on the car: writes ~/.config/metalphoenix/freenove.json
    mp-calibrate --duties 800,1600,2400,3200 --run-s 1.5
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import signal
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from bridge import prologue
from actors.body.freenove.core import CarParts
from actors.body.freenove.pca9685 import MAX_DUTY, WHEELS
from actors.body.freenove.settings import (
    DEFAULT_CAR_FILE, Calibration, CarSettings, SettingsError, WheelTable, load_settings, save_settings,
)
from actors.body.freenove.yaw import GyroYaw
from world.enums import wrap_deg
from world.robot_model import FREENOVE_4WD, RobotModel

STOP_BEFORE_WALL_M = 0.25
MIN_SPEED_RAD_S = 0.2
"""A duty whose measured speed is below this did not move the car (the motors' dead band)."""
POLL_S = 0.02


@dataclasses.dataclass(frozen=True, kw_only=True)
class Run:
    """One straight run: the duty (signed), how far it went (signed, along the heading), how
    much it turned (degrees, counter-clockwise) and how long the motors were on."""

    duty: int
    distance_m: float
    turned_deg: float
    elapsed_s: float

    def side_speeds(self, model: RobotModel) -> tuple[float, float]:
        """(left, right) wheel rad/s, positive along the duty's direction."""
        sign = 1.0 if self.duty > 0 else -1.0
        v = self.distance_m / self.elapsed_s
        half = sign * math.radians(self.turned_deg) / self.elapsed_s * model.track_m / 2.0
        return (v - half) / model.wheel_radius_m, (v + half) / model.wheel_radius_m


class Calibrator:
    """Drives the car's motors directly (no table) and measures with its own sensors."""

    def __init__(self, *, parts: CarParts, settle_s: float, ask: Callable[[str], str] = input,
                 clock: Callable[[], float] = time.monotonic, model: RobotModel = FREENOVE_4WD) -> None:
        self._parts = parts
        self._settle_s = settle_s
        self._ask = ask
        self._clock = clock
        self._model = model
        self.has_imu = isinstance(parts.yaw, GyroYaw)

    def front_m(self) -> float:
        """The median of five front readings; refuses to go on without a wall ahead."""
        readings = []
        for _ in range(5):
            front = self._parts.rangers.read()[0]
            if front is not None:
                readings.append(front)
            time.sleep(POLL_S)
        if len(readings) < 3:
            raise ValueError("no wall ahead within range: place the car 1-1.5 m from a wall, facing it")
        return statistics.median(readings)

    def _drive(self, duties: Sequence[int], run_s: float, *, watch_front: bool) -> tuple[float, float]:
        """Motors on for run_s (or until the wall is near); returns (elapsed_s, turned_deg)."""
        yaw = self._parts.yaw
        turned, last = 0.0, yaw.read(self._clock())
        start = self._clock()
        self._parts.motors.set_duties(duties)
        try:
            while self._clock() - start < run_s:
                time.sleep(POLL_S)
                now_yaw = yaw.read(self._clock())
                turned, last = turned + wrap_deg(now_yaw - last), now_yaw
                front = self._parts.rangers.read()[0]
                if watch_front and front is not None and front < STOP_BEFORE_WALL_M:
                    break
        finally:
            self._parts.motors.brake()
        elapsed = self._clock() - start
        deadline = self._clock() + self._settle_s
        while self._clock() < deadline:  # keep integrating the gyro while the car coasts
            time.sleep(POLL_S)
            now_yaw = yaw.read(self._clock())
            turned, last = turned + wrap_deg(now_yaw - last), now_yaw
        return elapsed, turned

    def straight(self, duty: int, run_s: float) -> Run:
        """All four wheels at duty (negative: reverse) for run_s, ranged against the wall."""
        before = self.front_m()
        elapsed, turned = self._drive((duty,) * len(WHEELS), run_s, watch_front=duty > 0)
        after = self.front_m()
        return Run(duty=duty, distance_m=abs(before - after), turned_deg=turned if self.has_imu else 0.0,
                   elapsed_s=elapsed)

    def spin(self, duty: int, spin_s: float) -> tuple[float, float]:
        """Spin counter-clockwise (left back, right forward); returns (degrees turned, seconds)."""
        duties = tuple(-duty if w.startswith("left") else duty for w in WHEELS)
        elapsed, turned = self._drive(duties, spin_s, watch_front=False)
        if not self.has_imu:
            answer = self._ask("How many degrees did the car turn (counter-clockwise)? ")
            try:
                turned = float(answer)
            except ValueError:
                raise ValueError(f"{answer!r} is not a number of degrees") from None
        return turned, elapsed


def side_table(points: Sequence[tuple[int, float]], direction: str) -> tuple[tuple[int, float], ...]:
    """The measured (duty, rad/s) points that moved the car, in increasing duty, keeping only
    speeds that increase with the duty (a noisy point below its predecessor is dropped)."""
    kept: list[tuple[int, float]] = []
    for duty, speed in sorted(points):
        if speed >= MIN_SPEED_RAD_S and (not kept or speed > kept[-1][1]):
            kept.append((duty, round(speed, 4)))
    if not kept:
        raise ValueError(f"no duty moved the car {direction}: try higher --duties")
    return tuple(kept)


def calibrate(*, calibrator: Calibrator, duties: Sequence[int], run_s: float, spin_duty: int, spin_s: float,
              model: RobotModel = FREENOVE_4WD, report: Callable[[str], None] = print) -> Calibration:
    """Measure every duty both ways and the spin; the calibration they give."""
    side_points: dict[tuple[str, str], list[tuple[int, float]]] = {
        (side, way): [] for side in ("left", "right") for way in ("forward", "reverse")}
    for duty in duties:
        for signed, way in ((duty, "forward"), (-duty, "reverse")):
            run = calibrator.straight(signed, run_s)
            left, right = run.side_speeds(model)
            side_points["left", way].append((duty, left))
            side_points["right", way].append((duty, right))
            report(f"duty {signed:+5d}: {run.distance_m:.3f} m in {run.elapsed_s:.2f} s, turned {run.turned_deg:+.1f} deg"
                   f" -> left {left:.2f} rad/s, right {right:.2f} rad/s")
    tables = {side: WheelTable(forward=side_table(side_points[side, "forward"], f"{side} forward"),
                               reverse=side_table(side_points[side, "reverse"], f"{side} reverse"))
              for side in ("left", "right")}
    wheels = {w: tables[w.split("_")[0]] for w in WHEELS}
    uncorrected = Calibration(wheels=wheels)
    turned, elapsed = calibrator.spin(spin_duty, spin_s)
    left, right = uncorrected.side_speeds(tuple(-spin_duty if w.startswith("left") else spin_duty for w in WHEELS))
    model_deg = math.degrees(model.body_twist(left, right)[1]) * elapsed
    gain = turned / model_deg
    report(f"spin at duty {spin_duty}: {turned:.1f} deg in {elapsed:.2f} s, the tables predict {model_deg:.1f} deg"
           f" -> spin gain {gain:.3f}")
    if not 0.1 <= gain <= 2.0:
        raise ValueError(f"spin gain {gain:.3f} is implausible (expected 0.1..2): was the angle right?")
    return Calibration(wheels=wheels, spin_gain=round(gain, 4))


def _duties(text: str) -> list[int]:
    try:
        duties = sorted({int(d) for d in text.split(",")})
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected duties like 1000,2000,3000") from None
    if not duties or not all(0 < d <= MAX_DUTY for d in duties):
        raise argparse.ArgumentTypeError(f"{text!r}: duties must be within 1..{MAX_DUTY}")
    return duties


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    parser = prologue.parser("mp-calibrate", __doc__)
    parser.add_argument("--car", type=Path, default=DEFAULT_CAR_FILE, help="car file to update (default %(default)s)")
    parser.add_argument("--hardware", default="real", choices=("real", "fake"), help="the car, or its simulated double")
    parser.add_argument("--maze", type=Path, default=Path("mazes/maze_1.txt"), help="maze of the fake hardware")
    parser.add_argument("--duties", type=_duties, default=[1000, 1500, 2000, 2500, 3000], help="duties to measure")
    parser.add_argument("--run-s", type=float, default=1.0, help="seconds of each straight run (default %(default)s)")
    parser.add_argument("--spin-duty", type=int, default=2000, help="duty of the spin, one of --duties (default %(default)s)")
    parser.add_argument("--spin-s", type=float, default=1.0, help="seconds of the spin (default %(default)s)")
    parser.add_argument("--settle-s", type=float, default=0.8,
                        help="pause after each run: the car stops, the sensors' median filter refreshes")
    args = parser.parse_args(argv)
    if args.spin_duty not in args.duties:
        parser.error(f"--spin-duty {args.spin_duty} must be one of --duties (the spin is compared with a measured speed)")
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))  # unwinds through the finally: brake
    try:
        settings = load_settings(args.car) if args.car.exists() else CarSettings()
        world = None
        if args.hardware == "fake":
            from world.geometry import build_world
            from world.maze_file import load_maze

            world = build_world(load_maze(args.maze))
        from actors.body.freenove.hardware import open_parts

        parts, _ = open_parts(settings=settings, hardware=args.hardware, world=world)
    except (SettingsError, ValueError, OSError) as exc:
        return prologue.refuse(exc, prog="mp-calibrate")
    try:
        calibrator = Calibrator(parts=parts, settle_s=args.settle_s)
        if not calibrator.has_imu:
            print("no MPU6050: the left/right split is not measured; you will be asked the spin angle")
        calibration = calibrate(calibrator=calibrator, duties=args.duties, run_s=args.run_s,
                                spin_duty=args.spin_duty, spin_s=args.spin_s)
    except ValueError as exc:
        print(f"mp-calibrate: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("mp-calibrate: interrupted, nothing written", file=sys.stderr)
        return 130
    finally:
        parts.close()
    save_settings(dataclasses.replace(settings, calibration=calibration), args.car)
    print(f"wrote {args.car}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

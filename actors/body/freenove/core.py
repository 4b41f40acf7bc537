"""The Freenove car as a body core: the interface the body actor drives (actors.body.registry).

``sense()`` reads the three ranges, the heading and the finish tape; ``apply()`` turns wheel
speeds into duties through the calibration and returns at once (real time only: the car
cannot lockstep). Safety is always on and does not depend on the actor's event loop:

- a watchdog thread brakes every wheel when ``apply`` has not been called for 0.3 s;
- a front echo under 0.05 m removes the forward part of the command (reverse and spins pass);
- any exception in ``sense``/``apply`` brakes before it propagates; ``close()`` (called by the
  actor's shutdown on SIGINT/SIGTERM, and at interpreter exit) brakes and releases the pins.
"""

from __future__ import annotations

import atexit
import logging
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

from actors.body.freenove.pca9685 import Motors
from actors.body.freenove.ranging import Reading, window
from actors.body.freenove.settings import Calibration
from actors.body.freenove.tape import Tape
from actors.body.freenove.yaw import YawSource
from actors.body.readings import GroundTruth, SensorReading
from world.robot_model import FREENOVE_4WD, RobotModel

WATCHDOG_S = 0.3
WATCH_MARGIN_S = 0.001
FRONT_STOP_M = 0.05

log = logging.getLogger("body.freenove")


class Rangers(Protocol):
    def read(self) -> Reading: ...

    def close(self) -> None: ...


@dataclass(kw_only=True)
class CarParts:
    """The drivers of one car, real or fake, and what else to release at close."""

    motors: Motors
    rangers: Rangers
    yaw: YawSource
    tape: Tape
    closers: Sequence[Callable[[], None]] = field(default_factory=tuple)

    def close(self) -> None:
        """Brake, then release the sensors, the pins and the bus (each even if another fails)."""
        for release in (self.motors.brake, self.rangers.close, self.tape.close, *self.closers):
            try:
                release()
            except Exception:  # noqa: BLE001 - release the rest anyway
                log.exception("closing the car")


def without_forward(left_rad_s: float, right_rad_s: float) -> tuple[float, float]:
    """The command with its forward speed removed: what remains of a forward arc is its spin."""
    mean = (left_rad_s + right_rad_s) / 2.0
    return (left_rad_s - mean, right_rad_s - mean) if mean > 0.0 else (left_rad_s, right_rad_s)


class FreenoveCore:
    """The real (or hardware-double) car behind the BodyCore interface."""

    def __init__(
        self, *, parts: CarParts, calibration: Calibration, model: RobotModel = FREENOVE_4WD,
        clock: Callable[[], float] = time.monotonic, truth: Callable[[], GroundTruth] | None = None,
        watchdog_s: float = WATCHDOG_S,
    ) -> None:
        self._parts = parts
        self._cal = calibration
        self._model = model
        self._clock = clock
        self._truth = truth
        self._watchdog_s = watchdog_s
        self._lock = threading.RLock()
        self._t0_s = clock()
        self._last_apply_s = self._t0_s
        self._front_m: float | None = None
        self._closed = False
        self.watchdog_stops = 0
        """How many times the watchdog had to brake."""
        parts.motors.brake()
        self._closing = threading.Event()
        self._watchdog = threading.Thread(target=self._watch, name="freenove-watchdog", daemon=True)
        self._watchdog.start()
        atexit.register(self.close)

    @property
    def dt_s(self) -> float:
        """The control period the actor calls apply at."""
        return self._model.control_period_s

    @property
    def time_s(self) -> float:
        """Robot time: wall-clock seconds since the core started."""
        return self._clock() - self._t0_s

    def sense(self) -> SensorReading:
        """The three ranges in the report's window, the heading and the finish tape."""
        try:
            with self._lock:
                front, left, right = self._parts.rangers.read()
                yaw = self._parts.yaw.read(self._clock())
                gate = self._parts.tape.on_tape()
                self._front_m = front
        except BaseException:
            self._brake_after_error("sense")
            raise
        return SensorReading(front_m=window(front), left_m=window(left), right_m=window(right), yaw_deg=yaw, gate=gate)

    def apply(self, left_rad_s: float, right_rad_s: float) -> None:
        """Set the wheel speeds (rad/s) until the next call; never moves forward into a wall."""
        try:
            if self._front_m is not None and self._front_m < FRONT_STOP_M:
                left_rad_s, right_rad_s = without_forward(left_rad_s, right_rad_s)
            duties = self._cal.duties(left_rad_s, right_rad_s)
            with self._lock:
                if self._closed:
                    raise RuntimeError("the Freenove core is closed")
                now = self._clock()
                self._last_apply_s = now
                self._parts.yaw.command(*self._cal.side_speeds(duties), now)  # before: it closes the last interval
                self._parts.motors.set_duties(duties)
        except BaseException:
            self._brake_after_error("apply")
            raise

    def truth(self) -> GroundTruth | None:
        """The simulated pose of the hardware double; None on the car."""
        return self._truth() if self._truth is not None else None

    @property
    def duties(self) -> tuple[int, ...]:
        """The four duties last written (wheel order of pca9685.WHEELS)."""
        return self._parts.motors.duties

    def close(self) -> None:
        """Brake, stop the watchdog, release the sensors and the bus. Safe to call twice."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
        self._closing.set()
        if threading.current_thread() is not self._watchdog:
            self._watchdog.join(timeout=1.0)
        try:
            self._brake()
        finally:
            self._parts.close()
            atexit.unregister(self.close)

    def _brake(self) -> None:
        with self._lock:
            try:
                self._parts.yaw.command(0.0, 0.0, self._clock())
            finally:
                self._parts.motors.brake()

    def _brake_after_error(self, where: str) -> None:
        try:
            self._brake()
        except Exception:  # noqa: BLE001 - the original error matters more
            log.exception("braking after an error in %s failed", where)

    def _watch(self) -> None:
        # Sleeps until just past the deadline of the last apply (a later apply only moves it on).
        timeout_s = self._watchdog_s
        while not self._closing.wait(timeout_s):
            try:
                with self._lock:
                    idle_s = self._clock() - self._last_apply_s
                    if idle_s <= self._watchdog_s:
                        timeout_s = self._watchdog_s - idle_s + WATCH_MARGIN_S
                        continue
                    timeout_s = self._watchdog_s
                    if any(self._parts.motors.duties):
                        self.watchdog_stops += 1
                        self._brake()
                        log.warning("no wheel command for %.2f s: wheels braked", idle_s)
            except Exception:  # noqa: BLE001 - keep watching; try to brake again soon
                timeout_s = WATCH_MARGIN_S * 10
                log.exception("watchdog")

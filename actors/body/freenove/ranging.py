"""The HC-SR04 ultrasonic sensors: three fixed ones, or the stock one swept on the pan servo.

A sensor is anything with gpiozero ``DistanceSensor``'s ``distance`` and ``max_distance``
(metres; ``distance`` reads ``max_distance`` when no echo came back). ``read()`` gives raw
(front, left, right) metres, None where nothing echoed; :func:`window` then applies the
report's window, where anything outside 0.03-0.40 m means "open".

The pan mode sweeps right, ahead, left, ahead in a thread (the servo needs ``settle_s`` per
move), so each reading can be a sweep old (about 0.6 s) and the side readings come from the
head, 0.10 m ahead of the chassis centre where the controller assumes the side sensors are.
"""

from __future__ import annotations

import threading
from typing import Protocol

from actors.body.freenove.pca9685 import PanServo
from world.robot_model import FREENOVE_4WD

Reading = tuple[float | None, float | None, float | None]
RAW_RANGE_M = 2.0
"""The sensors' own range: wider than the report's window (mp-calibrate ranges a wall)."""


class DistanceSensorLike(Protocol):
    """The part of gpiozero's DistanceSensor used here."""

    @property
    def distance(self) -> float: ...

    @property
    def max_distance(self) -> float: ...

    def close(self) -> None: ...


def echo_m(sensor: DistanceSensorLike) -> float | None:
    """The sensor's distance, None when no echo came back (it reads its max_distance)."""
    d = float(sensor.distance)
    return None if d >= sensor.max_distance else d


def window(distance_m: float | None, *, lo_m: float = FREENOVE_4WD.sensor_min_m,
           hi_m: float = FREENOVE_4WD.sensor_max_m) -> float | None:
    """The report's reading: the distance inside [lo_m, hi_m], else None ("open")."""
    return distance_m if distance_m is not None and lo_m <= distance_m <= hi_m else None


class FixedRangers:
    """Three sensors looking ahead, left and right."""

    def __init__(self, *, front: DistanceSensorLike, left: DistanceSensorLike, right: DistanceSensorLike) -> None:
        self._sensors = (front, left, right)

    def read(self) -> Reading:
        """Raw (front, left, right) metres, None where nothing echoed."""
        front, left, right = (echo_m(s) for s in self._sensors)
        return front, left, right

    def close(self) -> None:
        for sensor in self._sensors:
            sensor.close()


SWEEP = ((0.0, 2), (90.0, 0), (180.0, 1), (90.0, 0))
"""(pan angle, reading index): right, ahead, left, ahead — ahead twice as often."""


class PanRangers:
    """One sensor on the pan servo, swept in a thread; read() returns the latest of each."""

    def __init__(self, *, sensor: DistanceSensorLike, servo: PanServo, settle_s: float) -> None:
        self._sensor = sensor
        self._servo = servo
        self._settle_s = settle_s
        self._latest: list[float | None] = [None, None, None]
        self._stop = threading.Event()
        self.error: BaseException | None = None
        """Why the sweep thread ended early, if it did (read() then raises it)."""
        for step in SWEEP[:3]:  # one full sweep before the first read
            self._measure(*step)
        self._thread = threading.Thread(target=self._sweep, name="freenove-pan", daemon=True)
        self._thread.start()

    def _measure(self, angle_deg: float, index: int) -> bool:
        self._servo.point(angle_deg)
        if self._stop.wait(self._settle_s):
            return False
        self._latest[index] = echo_m(self._sensor)
        return True

    def _sweep(self) -> None:
        try:
            while True:
                for step in SWEEP:
                    if not self._measure(*step):
                        return
        except BaseException as exc:  # noqa: BLE001 - surfaced by read()
            self.error = exc

    def read(self) -> Reading:
        """The latest raw (front, left, right) metres."""
        if self.error is not None:
            raise RuntimeError(f"pan sensor sweep stopped: {self.error}") from self.error
        front, left, right = self._latest
        return front, left, right

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._servo.point(90.0)
        self._sensor.close()

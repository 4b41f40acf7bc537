"""The car file: how this car is wired and how its wheels respond (the calibration).

One JSON file per car (default ``~/.config/metalphoenix/freenove.json``)::

    {"wiring": {"rangers": "three", "left_pins": [5, 6], ...},
     "calibration": {"spin_gain": 0.8,
                     "wheels": {"left_front": {"forward": [[1000, 4.1], [2000, 9.5]],
                                               "reverse": [[1000, 4.0], [2000, 9.3]]}, ...}}}

Every key is optional; a missing file means the stock wiring and an uncalibrated linear table.
``mp-calibrate`` rewrites the calibration and keeps the wiring. A wheel's table is a list of
measured (duty, wheel rad/s) points per direction; speeds between points are interpolated
linearly, from (0, 0) up to the first point, and clamped to the last point's duty above it.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from actors.body.freenove.pca9685 import MAX_DUTY, WHEELS, clamp_duty

DEFAULT_CAR_FILE = Path.home() / ".config" / "metalphoenix" / "freenove.json"
UNCALIBRATED_MAX_RAD_S = 18.0
"""Wheel speed assumed at full duty before calibration (a guess: about 0.6 m/s)."""


class SettingsError(ValueError):
    """A car file that cannot be used; the message is one line naming the file and key."""


@dataclass(frozen=True, kw_only=True)
class Wiring:
    """Where the sensors are connected (BCM GPIO numbers) and which ones the car has."""

    rangers: str = "three"
    """'three': front/left/right HC-SR04s (the original team's car); 'pan': the stock kit's
    single sensor on the pan servo, swept right/front/left."""
    front_pins: tuple[int, int] = (27, 22)
    """(trigger, echo) of the front sensor: the stock kit's sensor (also the pan mode's)."""
    left_pins: tuple[int, int] = (5, 6)
    right_pins: tuple[int, int] = (13, 19)
    pan_settle_s: float = 0.15
    """Time the pan servo needs to reach a new angle before the sensor is read."""
    ir_pins: tuple[int, int, int] = (14, 15, 23)
    tape_level_high: bool = True
    """The IR modules drive their output high over black tape (the vendor's value 1)."""
    imu: str = "auto"
    """'auto': use an MPU6050 if one answers on the bus; 'mpu6050': require it; 'none'."""
    i2c_bus: int = 1

    def __post_init__(self) -> None:
        if self.rangers not in ("three", "pan"):
            raise ValueError(f"wiring.rangers={self.rangers!r} must be 'three' or 'pan'")
        if self.imu not in ("auto", "mpu6050", "none"):
            raise ValueError(f"wiring.imu={self.imu!r} must be 'auto', 'mpu6050' or 'none'")
        if not 0.0 <= self.pan_settle_s <= 2.0:
            raise ValueError(f"wiring.pan_settle_s={self.pan_settle_s} must be within 0..2 s")


@dataclass(frozen=True, kw_only=True)
class WheelTable:
    """Measured (duty, rad/s) points of one wheel, per direction, both as positive numbers."""

    forward: tuple[tuple[int, float], ...]
    reverse: tuple[tuple[int, float], ...]

    def __post_init__(self) -> None:
        for name in ("forward", "reverse"):
            points = getattr(self, name)
            if not points:
                raise ValueError(f"{name}: no points")
            duties = [d for d, _ in points]
            speeds = [w for _, w in points]
            if any(not 0 < d <= MAX_DUTY for d in duties) or any(b <= a for a, b in zip(duties, duties[1:])):
                raise ValueError(f"{name}: duties {duties} must increase within 1..{MAX_DUTY}")
            if any(not (math.isfinite(w) and w > 0) for w in speeds) or any(b <= a for a, b in zip(speeds, speeds[1:])):
                raise ValueError(f"{name}: speeds {speeds} must be positive and increase with the duty")

    def duty(self, rad_s: float) -> int:
        """Signed duty for a signed wheel speed."""
        points = self.forward if rad_s >= 0 else self.reverse
        xs = [0.0, *(w for _, w in points)]
        ys = [0.0, *(float(d) for d, _ in points)]
        return clamp_duty(math.copysign(float(np.interp(abs(rad_s), xs, ys)), rad_s))

    def rad_s(self, duty: int) -> float:
        """Signed wheel speed for a signed duty (the inverse; for the simulated car)."""
        points = self.forward if duty >= 0 else self.reverse
        xs = [0.0, *(float(d) for d, _ in points)]
        ys = [0.0, *(w for _, w in points)]
        return math.copysign(float(np.interp(abs(duty), xs, ys)), duty)


def linear_table(max_rad_s: float = UNCALIBRATED_MAX_RAD_S) -> WheelTable:
    """A table proportional to the duty: max_rad_s at full duty, both ways."""
    points = ((MAX_DUTY, max_rad_s),)
    return WheelTable(forward=points, reverse=points)


@dataclass(frozen=True, kw_only=True)
class Calibration:
    """Every wheel's table and the spin gain (measured yaw rate / the model's, for the
    yaw estimate of a car without an IMU)."""

    wheels: dict[str, WheelTable] = field(default_factory=lambda: {w: linear_table() for w in WHEELS})
    spin_gain: float = 1.0

    def __post_init__(self) -> None:
        if sorted(self.wheels) != sorted(WHEELS):
            raise ValueError(f"calibration.wheels must name {', '.join(WHEELS)}")
        if not 0.1 <= self.spin_gain <= 2.0:
            raise ValueError(f"calibration.spin_gain={self.spin_gain} must be within 0.1..2")

    def duties(self, left_rad_s: float, right_rad_s: float) -> tuple[int, ...]:
        """The four duties, in wheel order, for left/right side speeds."""
        sides = {"left": left_rad_s, "right": right_rad_s}
        return tuple(self.wheels[w].duty(sides[w.split("_")[0]]) for w in WHEELS)

    def side_speeds(self, duties: tuple[int, ...]) -> tuple[float, float]:
        """(left, right) rad/s the four duties give: the mean of each side's two wheels."""
        speeds = [self.wheels[w].rad_s(d) for w, d in zip(WHEELS, duties)]
        left = [s for w, s in zip(WHEELS, speeds) if w.startswith("left")]
        right = [s for w, s in zip(WHEELS, speeds) if w.startswith("right")]
        return sum(left) / len(left), sum(right) / len(right)


@dataclass(frozen=True, kw_only=True)
class CarSettings:
    """The whole car file."""

    wiring: Wiring = field(default_factory=Wiring)
    calibration: Calibration = field(default_factory=Calibration)


def load_settings(path: Path) -> CarSettings:
    """Read a car file; a broken one raises SettingsError naming the file and the key."""
    try:
        raw = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise SettingsError(f"{path}: no such car file (run mp-calibrate to write one)") from None
    except (OSError, json.JSONDecodeError) as exc:
        raise SettingsError(f"{path}: {exc}") from None
    try:
        if not isinstance(raw, dict):
            raise ValueError("the file must hold a JSON object")
        _only(raw, {"wiring", "calibration"}, "")
        return CarSettings(wiring=_wiring(raw.get("wiring", {})), calibration=_calibration(raw.get("calibration", {})))
    except (ValueError, TypeError) as exc:
        raise SettingsError(f"{path}: {exc}") from None


def save_settings(settings: CarSettings, path: Path) -> None:
    """Write a car file (parents created) that load_settings reads back unchanged."""
    cal = settings.calibration
    data: dict[str, Any] = {
        "wiring": dataclasses.asdict(settings.wiring),
        "calibration": {
            "spin_gain": cal.spin_gain,
            "wheels": {w: {"forward": [list(p) for p in t.forward], "reverse": [list(p) for p in t.reverse]}
                       for w, t in cal.wheels.items()},
        },
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")


def _only(raw: dict[str, Any], allowed: set[str], where: str) -> None:
    unknown = sorted(set(raw) - allowed)
    if unknown:
        raise ValueError(f"unknown key {where}{unknown[0]} (known: {', '.join(sorted(allowed))})")


def _wiring(raw: Any) -> Wiring:
    if not isinstance(raw, dict):
        raise ValueError("wiring must be a JSON object")
    names = {f.name for f in dataclasses.fields(Wiring)}
    _only(raw, names, "wiring.")
    kwargs: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in raw.items()}
    for key, value in kwargs.items():
        default = getattr(Wiring(), key)
        if isinstance(default, tuple) and not (isinstance(value, tuple) and len(value) == len(default)
                                                 and all(isinstance(p, int) and 0 <= p <= 27 for p in value)):
            raise ValueError(f"wiring.{key}={raw[key]!r} must be {len(default)} GPIO numbers 0..27")
        wanted = (int, float) if isinstance(default, float) else type(default)
        if not isinstance(value, wanted) or (isinstance(value, bool) and not isinstance(default, bool)):
            raise ValueError(f"wiring.{key}={raw[key]!r} must be a {type(default).__name__}")
    return Wiring(**kwargs)


def _calibration(raw: Any) -> Calibration:
    if not isinstance(raw, dict):
        raise ValueError("calibration must be a JSON object")
    _only(raw, {"wheels", "spin_gain"}, "calibration.")
    kwargs: dict[str, Any] = {}
    if "spin_gain" in raw:
        kwargs["spin_gain"] = float(raw["spin_gain"])
    if "wheels" in raw:
        wheels = raw["wheels"]
        if not isinstance(wheels, dict):
            raise ValueError("calibration.wheels must be a JSON object")
        _only(wheels, set(WHEELS), "calibration.wheels.")
        tables = {}
        for wheel in WHEELS:
            where = f"calibration.wheels.{wheel}"
            entry = wheels.get(wheel)
            if not isinstance(entry, dict):
                raise ValueError(f"{where} is missing (every wheel needs a table)")
            try:
                tables[wheel] = WheelTable(forward=_points(entry, "forward"), reverse=_points(entry, "reverse"))
            except (ValueError, TypeError) as exc:
                raise ValueError(f"{where}.{exc}") from None
        kwargs["wheels"] = tables
    return Calibration(**kwargs)


def _points(entry: dict[str, Any], direction: str) -> tuple[tuple[int, float], ...]:
    raw = entry.get(direction)
    if not isinstance(raw, list) or not all(
        isinstance(p, list) and len(p) == 2 and all(isinstance(v, (int, float)) for v in p) for p in raw
    ):
        raise ValueError(f"{direction}: must be a list of [duty, rad_s] number pairs")
    return tuple((int(d), float(w)) for d, w in raw)

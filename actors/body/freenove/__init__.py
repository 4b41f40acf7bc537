"""The real Freenove 4WD car as a body, and its hardware-free double.

``make_freenove_core(world=..., hardware="real")`` on the car's Raspberry Pi drives the
PCA9685 motors, the HC-SR04 rangers, the MPU6050 (if fitted) and the IR tape sensors;
``hardware="fake"`` builds the same drivers on a fake I2C bus and gpiozero mock pins that
answer from a simulated robot in ``world``. See docs/freenove.md.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from actors.body.freenove.core import FreenoveCore
from actors.body.freenove.settings import DEFAULT_CAR_FILE, CarSettings, load_settings
from world.geometry import World

__all__ = ["FreenoveCore", "make_freenove_core", "read_car_file"]

log = logging.getLogger("body.freenove")


def read_car_file(path: Path | None, *, hardware: str = "real") -> CarSettings:
    """The car file at path; without one, the default file on the car if it exists, else the
    stock settings (the fake never reads the default file: tests must not depend on it)."""
    if path is not None:
        return load_settings(path)
    if hardware == "real" and DEFAULT_CAR_FILE.exists():
        return load_settings(DEFAULT_CAR_FILE)
    if hardware == "real":
        log.warning("no car file at %s: stock wiring, uncalibrated wheels (run mp-calibrate)", DEFAULT_CAR_FILE)
    return CarSettings()


def make_freenove_core(
    *, world: World | None, hardware: str = "real", noise_sigma_m: float = 0.0, seed: int = 0,
    gui: bool = False, car_file: Path | None = None, **_: Any,
) -> FreenoveCore:
    """The car's body core. world gives the start heading (north without one) and, for the
    fake hardware, the maze the simulated car drives in; noise and seed apply to the fake."""
    from actors.body.freenove.hardware import open_parts

    settings = read_car_file(car_file, hardware=hardware)
    parts, truth = open_parts(settings=settings, hardware=hardware, world=world,
                              noise_sigma_m=noise_sigma_m, seed=seed)
    return FreenoveCore(parts=parts, calibration=settings.calibration, truth=truth)

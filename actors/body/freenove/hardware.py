"""The car's drivers on the real hardware or on its hardware-free double, by name."""

from __future__ import annotations

import math
from collections.abc import Callable

from actors.body.freenove.car import build_parts, real_bus_and_sensors
from actors.body.freenove.core import CarParts
from actors.body.readings import GroundTruth
from actors.body.freenove.fake import fake_parts
from actors.body.freenove.settings import CarSettings
from world.geometry import World


def open_parts(
    *, settings: CarSettings, hardware: str, world: World | None, noise_sigma_m: float = 0.0, seed: int = 0,
) -> tuple[CarParts, Callable[[], GroundTruth] | None]:
    """The car's drivers on the real hardware or on the fake (then also its ground truth).
    The start heading is the maze's (north without one)."""
    start_yaw_deg = math.degrees(world.start_pose[2]) if world is not None else 90.0
    if hardware == "real":
        bus, make_sensor = real_bus_and_sensors(settings)
        return build_parts(settings=settings, bus=bus, make_sensor=make_sensor, start_yaw_deg=start_yaw_deg), None
    if hardware != "fake":
        raise ValueError(f"hardware {hardware!r} must be 'real' or 'fake'")
    if world is None:
        raise ValueError("the fake Freenove hardware needs a maze (--maze)")
    parts, car = fake_parts(settings=settings, world=world, start_yaw_deg=start_yaw_deg,
                            noise_sigma_m=noise_sigma_m, seed=seed)
    return parts, car.truth

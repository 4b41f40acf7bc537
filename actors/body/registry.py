"""The registry of body kinds: every body speaks the same keys and messages.

A kind is a name and a factory for the body's simulation (or hardware) core, an object with
``dt_s``, ``time_s``, ``sense()``, ``apply(left_rad_s, right_rad_s)``, ``truth()`` and
``close()``. ``python -m actors.body --kind NAME`` runs any of them; tests are parametrised
over ``body_kinds()``.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, Protocol

from actors.body.readings import GroundTruth, SensorReading


class BodyCore(Protocol):
    """What the body actor drives, simulated or real."""

    @property
    def dt_s(self) -> float: ...

    @property
    def time_s(self) -> float: ...

    def sense(self) -> SensorReading: ...

    def apply(self, left_rad_s: float, right_rad_s: float) -> None: ...

    def truth(self) -> GroundTruth | None: ...

    def close(self) -> None: ...


@dataclass(frozen=True, kw_only=True)
class BodyKind:
    """A registered body: how to build its core and whether it can run in lockstep."""

    name: str
    make: Callable[..., BodyCore]
    """make(world=World, noise_sigma_m=float, seed=int, gui=bool, hardware=str, car_file=Path) -> BodyCore."""
    lockstep: bool = True
    description: str = ""


_REGISTRY: dict[str, BodyKind] = {}


def register(kind: BodyKind) -> None:
    """Add a body kind (a name can be registered once)."""
    if kind.name in _REGISTRY:
        raise ValueError(f"body kind {kind.name!r} is already registered")
    _REGISTRY[kind.name] = kind


def body_kinds() -> tuple[str, ...]:
    """Names of every registered body kind."""
    return tuple(_REGISTRY)


def get_body(name: str) -> BodyKind:
    """The body kind called name; a one-line error lists the known kinds."""
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ValueError(f"unknown body kind {name!r}; known: {', '.join(_REGISTRY)}") from None


def _kinematic(*, world: Any, noise_sigma_m: float = 0.0, seed: int = 0, **_: Any) -> BodyCore:
    from actors.body.kinematic_sim import KinematicSim

    return KinematicSim(world=world, noise_sigma_m=noise_sigma_m, seed=seed)


def _pybullet(*, world: Any, noise_sigma_m: float = 0.0, seed: int = 0, gui: bool = False, **_: Any) -> BodyCore:
    with _quiet_stderr():  # pybullet prints its build time from C on import
        from actors.body.pybullet_sim import PyBulletSim

    return PyBulletSim(world=world, noise_sigma_m=noise_sigma_m, seed=seed, gui=gui)


def _freenove(**kw: Any) -> BodyCore:
    from actors.body.freenove import make_freenove_core

    return make_freenove_core(**kw)


@contextlib.contextmanager
def _quiet_stderr() -> Iterator[None]:
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
        yield
    finally:
        ctypes.CDLL(None).fflush(None)  # C stdio buffers too, before stderr comes back
        os.dup2(saved, 2)
        os.close(saved)


register(BodyKind(name="pybullet", make=_pybullet, description="PyBullet physics of the Freenove 4WD (default)"))
register(BodyKind(name="kinematic", make=_kinematic, description="exact skid-steer kinematics, no physics: fast, deterministic"))
register(BodyKind(name="freenove", make=_freenove, lockstep=False,
                  description="the real Freenove 4WD car, real time only (--hardware fake: its hardware-free double)"))

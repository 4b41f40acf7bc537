"""The registry of body kinds: every body speaks the same keys and messages.

A kind is a subclass of ``BodyKind`` with a ``name``, registered when it is defined: its
docstring's first line describes it, its class attributes tell launch how to start it (here or
elsewhere, simulated or the car's hardware, in lockstep or not) and its ``make`` builds the
body's simulation (or hardware) core, an object with ``dt_s``, ``time_s``, ``sense()``,
``apply(left_rad_s, right_rad_s)``, ``truth()`` and ``close()``. ``--body`` (launch) and
``--kind`` (``python -m actors.body``) offer every kind; tests are parametrised over
``body_kinds()``.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, Protocol

from actors.registry import register

if TYPE_CHECKING:
    from world.geometry import World

DEFAULT_BODY = "pybullet"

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


class WrappedCore:
    """A body core in front of another (faults, realism): everything passes through to the
    wrapped core but what a subclass overrides."""

    def __init__(self, *, core: BodyCore) -> None:
        self._core = core

    @property
    def core(self) -> BodyCore:
        """The wrapped core."""
        return self._core

    @property
    def dt_s(self) -> float:
        return self._core.dt_s

    @property
    def time_s(self) -> float:
        return self._core.time_s

    def sense(self) -> SensorReading:
        return self._core.sense()

    def apply(self, left_rad_s: float, right_rad_s: float) -> None:
        self._core.apply(left_rad_s, right_rad_s)

    def truth(self) -> GroundTruth | None:
        return self._core.truth()

    def close(self) -> None:
        self._core.close()


class BodyKind:
    """A kind of body; a subclass with a ``name`` is registered under it."""

    name: ClassVar[str]
    """What ``--body`` and ``--kind`` call it."""
    description: ClassVar[str]
    """Its docstring's first paragraph (set on registration)."""
    local: ClassVar[bool] = True
    """launch starts it on this machine; False: it is started elsewhere (e.g. on the car) and
    launch waits for it, watching it as a remote actor."""
    simulated: ClassVar[bool] = True
    """A simulation: ``--fault`` can inject sensor faults into it."""
    hardware: ClassVar[bool] = False
    """Drives the car's hardware, or its hardware-free double: ``--hardware real|fake`` chooses."""
    lockstep: ClassVar[bool] = True
    """It can run tick by tick with the controller (else in real time only)."""

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        register(cls, _REGISTRY, what="body kind")

    @classmethod
    def make(cls, *, world: World | None, noise_sigma_m: float = 0.0, seed: int = 0, gui: bool = False,
             hardware: str = "real", car_file: Path | None = None) -> BodyCore:
        """The body's core: in world (a simulation's maze), noise and seed for simulated
        sensors, gui for a window, hardware and car_file for the car."""
        raise NotImplementedError


_REGISTRY: dict[str, type[BodyKind]] = {}


def bodies() -> dict[str, type[BodyKind]]:
    """Every registered body kind by name, in the order they were defined."""
    return dict(_REGISTRY)


def body_kinds() -> tuple[str, ...]:
    """Names of every registered body kind."""
    return tuple(_REGISTRY)


def get_body(name: str) -> type[BodyKind]:
    """The body kind called name; a one-line error lists the known kinds."""
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ValueError(f"unknown body kind {name!r}; known: {', '.join(_REGISTRY)}") from None


class PyBullet(BodyKind):
    """PyBullet physics of the Freenove 4WD."""

    name = "pybullet"

    @classmethod
    def make(cls, *, world: World | None, noise_sigma_m: float = 0.0, seed: int = 0, gui: bool = False,
             hardware: str = "real", car_file: Path | None = None) -> BodyCore:
        with _quiet_stderr():  # pybullet prints its build time from C on import
            from actors.body.pybullet_sim import PyBulletSim

        return PyBulletSim(world=_maze(world, cls.name), noise_sigma_m=noise_sigma_m, seed=seed, gui=gui)


class Kinematic(BodyKind):
    """Exact skid-steer kinematics, no physics: fast, deterministic."""

    name = "kinematic"

    @classmethod
    def make(cls, *, world: World | None, noise_sigma_m: float = 0.0, seed: int = 0, gui: bool = False,
             hardware: str = "real", car_file: Path | None = None) -> BodyCore:
        from actors.body.kinematic_sim import KinematicSim

        return KinematicSim(world=_maze(world, cls.name), noise_sigma_m=noise_sigma_m, seed=seed)


class Freenove(BodyKind):
    """The real Freenove 4WD car, real time only (--hardware fake: its hardware-free double)."""

    name = "freenove"
    simulated = False
    hardware = True
    lockstep = False

    @classmethod
    def make(cls, *, world: World | None, noise_sigma_m: float = 0.0, seed: int = 0, gui: bool = False,
             hardware: str = "real", car_file: Path | None = None) -> BodyCore:
        from actors.body.freenove import make_freenove_core

        return make_freenove_core(world=world, noise_sigma_m=noise_sigma_m, seed=seed, gui=gui, hardware=hardware,
                                  car_file=car_file)


class Remote(BodyKind):
    """No body started here: launch waits for one started elsewhere, e.g. on the car."""

    name = "remote"
    local = False
    simulated = False
    lockstep = False

    @classmethod
    def make(cls, *, world: World | None, noise_sigma_m: float = 0.0, seed: int = 0, gui: bool = False,
             hardware: str = "real", car_file: Path | None = None) -> BodyCore:
        raise ValueError(f"body kind {cls.name!r} is made on the other machine, with the kind it has there")


def _maze(world: World | None, kind: str) -> World:
    if world is None:
        raise ValueError(f"body kind {kind!r} needs a maze to simulate")
    return world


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

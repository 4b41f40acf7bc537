"""Sensor-fault injection around any body core: stuck, dropping out, noisy.

``FaultyBody(core=..., faults=[...], seed=...)`` is itself a body core (the BodyCore protocol of
actors.body.registry): it forwards everything to the wrapped core and only rewrites the three
proximity readings of ``sense()`` while a fault is active. Faults are timed in robot time and
the noise is drawn from a seeded generator, so a faulty run replays exactly.

A fault is written ``KIND:SENSORS[=VALUE][@START_S[+DURATION_S]]`` (``parse_fault``), e.g.
``stuck:front=0.30@20`` (front reads 0.30 m from t = 20 s on), ``stuck:left@20+5`` (left keeps the
reading it had at t = 20 s, for 5 s), ``dropout:all@30+1`` (no reading at all, None, for 1 s from
t = 30 s), ``noise:all=0.01`` (Gaussian noise of sigma 0.01 m on every sensor, the whole run).
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Literal, cast

import numpy as np

from actors.body.readings import SensorReading
from actors.body.registry import BodyCore, WrappedCore
from world.robot_model import FREENOVE_4WD, RobotModel

SENSORS: tuple[str, ...] = ("front", "left", "right")
FaultKind = Literal["stuck", "dropout", "noise"]
KINDS: tuple[str, ...] = ("stuck", "dropout", "noise")
MAX_SIGMA_M = 0.10
"""The largest noise sigma accepted: beyond it a reading says nothing about the wall."""

_SYNTAX = re.compile(
    r"(?P<kind>[a-z]+):(?P<sensors>[a-z,]+)(?:=(?P<value>[^@]+))?"
    r"(?:@(?P<start>[^+]+)(?:\+(?P<duration>.+))?)?"
)


@dataclass(frozen=True, kw_only=True)
class Fault:
    """One fault of some sensors over the robot-time window [start_s, start_s + duration_s)."""

    kind: FaultKind
    sensors: tuple[str, ...] = SENSORS
    start_s: float = 0.0
    duration_s: float = math.inf
    value_m: float | None = None
    """stuck: the reading it sticks at (None: the reading when it sticks); noise: the sigma."""

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"fault kind {self.kind!r} is not one of {', '.join(KINDS)}")
        unknown = [s for s in self.sensors if s not in SENSORS]
        if unknown or not self.sensors:
            raise ValueError(f"fault sensor {(unknown or [''])[0]!r} is not one of {', '.join(SENSORS)}, all")
        if not (math.isfinite(self.start_s) and self.start_s >= 0.0):
            raise ValueError(f"fault start {self.start_s} s must be a time >= 0")
        if not self.duration_s > 0.0:
            raise ValueError(f"fault duration {self.duration_s} s must be > 0")
        value = self.value_m
        if self.kind == "noise" and not (value is not None and 0.0 < value <= MAX_SIGMA_M):
            raise ValueError(f"noise sigma {value} m must be in (0, {MAX_SIGMA_M}]")
        if self.kind == "stuck" and value is not None and not (math.isfinite(value) and value >= 0.0):
            raise ValueError(f"stuck value {value} m must be a distance >= 0")
        if self.kind == "dropout" and value is not None:
            raise ValueError("a dropout takes no value (the reading is None)")

    def active(self, t_s: float) -> bool:
        """Whether the fault is on at robot time t_s."""
        return self.start_s <= t_s < self.start_s + self.duration_s


def parse_fault(text: str) -> Fault:
    """A fault from its text form (see the module docstring); ValueError in one line."""
    match = _SYNTAX.fullmatch(text.strip())
    if match is None:
        raise ValueError(f"fault {text!r} is not KIND:SENSORS[=VALUE][@START_S[+DURATION_S]], "
                         "e.g. stuck:front=0.3@20, dropout:all@30+1, noise:all=0.01")
    names = tuple(dict.fromkeys(match["sensors"].split(",")))
    sensors = SENSORS if names == ("all",) else names

    def number(group: str) -> float | None:
        raw = match[group]
        if raw is None:
            return None
        try:
            return float(raw)
        except ValueError:
            raise ValueError(f"fault {text!r}: {group} {raw!r} is not a number") from None

    try:
        value_m, start_s, duration_s = number("value"), number("start"), number("duration")
        return Fault(kind=cast(FaultKind, match["kind"]), sensors=sensors, value_m=value_m,  # Fault checks the kind
                     start_s=start_s or 0.0, duration_s=math.inf if duration_s is None else duration_s)
    except ValueError as exc:
        raise ValueError(f"fault {text!r}: {exc}") from None


class FaultyBody(WrappedCore):
    """A body core whose proximity readings suffer the given faults (in their order)."""

    def __init__(self, *, core: BodyCore, faults: Sequence[Fault], seed: int = 0,
                 model: RobotModel = FREENOVE_4WD) -> None:
        super().__init__(core=core)
        self._faults = tuple(faults)
        self._rng = np.random.default_rng(seed)
        self._window = (model.sensor_min_m, model.sensor_max_m)
        self._stuck: dict[tuple[int, str], float | None] = {}

    def sense(self) -> SensorReading:
        """The wrapped core's reading with the active faults applied to front, left and right."""
        reading = self._core.sense()
        ranges = {"front": reading.front_m, "left": reading.left_m, "right": reading.right_m}
        t_s = self._core.time_s
        for k, fault in enumerate(self._faults):
            if not fault.active(t_s):
                continue
            for name in fault.sensors:
                ranges[name] = self._faulty(k, fault, name, ranges[name])
        return replace(reading, front_m=ranges["front"], left_m=ranges["left"], right_m=ranges["right"])

    def _faulty(self, k: int, fault: Fault, name: str, reading: float | None) -> float | None:
        if fault.kind == "dropout":
            return None
        if fault.kind == "stuck":
            if (k, name) not in self._stuck:
                self._stuck[k, name] = reading if fault.value_m is None else fault.value_m
            return self._stuck[k, name]
        if reading is None:
            return None  # nothing within the window: noise cannot make a wall appear
        assert fault.value_m is not None
        noisy = reading + float(self._rng.normal(0.0, fault.value_m))
        lo, hi = self._window
        return noisy if lo <= noisy <= hi else None

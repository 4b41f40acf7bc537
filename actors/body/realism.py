"""Realism profiles: the car's parts as they behave, around a simulated body core.

``Realism`` is a named set of effects (docs/realism.md gives each one's source and default):
the HC-SR04 ultrasonic rangers (beam, incidence, range, noise, firing cycle, lost echoes), the
motors (per-wheel gain spread, dead band, battery sag), skid-steer slip, the MPU6050 heading
(residual bias, drift, noise) and the command link's latency with jitter. ``PROFILES`` holds
``ideal`` (no effect: the published runs) and ``car``. A profile is written
``NAME[,-EFFECT...]`` (``parse_realism``), e.g. ``car,-latency,-gyro``: the car without those
two effects.

``RealisticBody(core=..., world=..., realism=..., seed=...)`` is itself a body core: it senses
from the core's true pose with its own beam model, reads the heading through a gyro model and
passes the wheel commands on through the link and motor models. Every draw comes from a
generator seeded with ``seed``, so the same seed gives the same run. Wheel gains and tyre slip
act inside the physics (``make_realistic``), where the pybullet body has them per wheel.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, fields, replace

import msgspec
import numpy as np

from actors.body.readings import GroundTruth, SensorReading
from bridge.messages import ControllerConfig
from actors.body.registry import BodyCore, WrappedCore, get_body
from actors.controller.echoes import CONFIRM_FRAMES
from world.enums import wrap_deg
from world.geometry import World
from world.robot_model import FREENOVE_4WD, RobotModel

SENSOR_ORDER: tuple[str, ...] = ("front", "left", "right")
"""The order the rangers are fired in, one after another (never two at once)."""
BEAM_RAYS = 7
"""Rays across one beam (odd: one on the axis)."""


@dataclass(frozen=True, kw_only=True)
class Realism:
    """Every effect of a profile; each field's zero (or one, for factors) is the ideal body."""

    name: str = "ideal"
    beam_half_angle_deg: float = 0.0
    """Half-angle of the ultrasonic beam; the nearest echo within it is the reading."""
    max_incidence_deg: float = 90.0
    """A wall met at a steeper incidence (from its normal) sends no echo back."""
    range_min_m: float = 0.0
    range_max_m: float = math.inf
    """The ranger's own window (the controller's sensor window applies after it)."""
    noise_floor_m: float = 0.0
    noise_fraction: float = 0.0
    """Range noise: sigma = floor + fraction x distance."""
    echo_cycle_s: float = 0.0
    """Each ranger is fired once per cycle, the three in turn (0: all three at every sense)."""
    echo_loss: float = 0.0
    """Probability that a measurement hears no echo (read as nothing within range)."""
    wheel_gain_spread: float = 0.0
    """Each wheel's speed gain is drawn once per run from 1 +- this (uniform)."""
    dead_band_rad_s: float = 0.0
    """A wheel command under this does not turn the wheel (the duty is below what moves it)."""
    battery_sag_per_s: float = 0.0
    """Fraction of wheel speed lost per second of the run (the battery's voltage falls)."""
    tyre_mu_long: float = 1.0
    tyre_mu_lat: float = 0.1
    """Tyre-floor friction of the pybullet body (its defaults: the ideal body)."""
    spin_efficiency: float = 1.0
    """Kinematic body: the share of the commanded spin rate the wheels achieve (skid slip)."""
    gyro_bias_deg_s: float = 0.0
    """Residual bias after the start-up calibration, drawn once per run within +- this."""
    gyro_drift_deg_s_per_sqrt_s: float = 0.0
    """Random walk of the bias (it wanders as the chip warms)."""
    gyro_noise_deg: float = 0.0
    """White noise on each heading reading."""
    latency_s: float = 0.0
    latency_jitter_s: float = 0.0
    """Delay of each wheel command on the link (Wi-Fi): mean and standard deviation, in order."""

    def without(self, *effects: str) -> Realism:
        """This profile with the named effects (keys of ``EFFECTS``) set back to ideal."""
        ideal = Realism()
        changes: dict[str, object] = {}
        for effect in effects:
            if effect not in EFFECTS:
                raise ValueError(f"realism effect {effect!r} is not one of {', '.join(EFFECTS)}")
            for name in EFFECTS[effect]:
                changes[name] = getattr(ideal, name)
        return replace(self, name=",".join([self.name, *(f"-{e}" for e in effects)]), **changes)  # type: ignore[arg-type]  # field names from EFFECTS, values of their own fields

    @property
    def ideal(self) -> bool:
        """No effect at all: the body is the plain simulation."""
        ideal = Realism()
        return all(getattr(self, f.name) == getattr(ideal, f.name) for f in fields(self) if f.name != "name")

    @property
    def senses(self) -> bool:
        """An effect on the rangers: the beam model replaces the core's rays."""
        return any(name in EFFECTS[e] for e in ("beam", "incidence", "range", "noise", "cycle", "loss")
                   for name in self._changed())

    def _changed(self) -> list[str]:
        ideal = Realism()
        return [f.name for f in fields(self) if f.name != "name" and getattr(self, f.name) != getattr(ideal, f.name)]


EFFECTS: dict[str, tuple[str, ...]] = {
    "beam": ("beam_half_angle_deg",),
    "incidence": ("max_incidence_deg",),
    "range": ("range_min_m", "range_max_m"),
    "noise": ("noise_floor_m", "noise_fraction"),
    "cycle": ("echo_cycle_s",),
    "loss": ("echo_loss",),
    "gain": ("wheel_gain_spread",),
    "deadband": ("dead_band_rad_s",),
    "sag": ("battery_sag_per_s",),
    "slip": ("tyre_mu_long", "tyre_mu_lat", "spin_efficiency"),
    "gyro": ("gyro_bias_deg_s", "gyro_drift_deg_s_per_sqrt_s", "gyro_noise_deg"),
    "latency": ("latency_s", "latency_jitter_s"),
}
"""Effect name (what ``-EFFECT`` switches off) -> the fields it sets."""

CAR = Realism(
    name="car",
    beam_half_angle_deg=15.0, max_incidence_deg=40.0, range_min_m=0.02, range_max_m=4.0,
    noise_floor_m=0.003, noise_fraction=0.005, echo_cycle_s=0.060, echo_loss=0.02,
    wheel_gain_spread=0.08, dead_band_rad_s=1.0, battery_sag_per_s=0.05 / 600.0,
    tyre_mu_long=0.8, tyre_mu_lat=0.15, spin_efficiency=0.85,
    gyro_bias_deg_s=0.02, gyro_drift_deg_s_per_sqrt_s=0.001, gyro_noise_deg=0.05,
    latency_s=0.020, latency_jitter_s=0.010,
)
"""The Freenove 4WD as its parts behave (values and sources: docs/realism.md)."""

PROFILES: dict[str, Realism] = {"ideal": Realism(), "car": CAR}
DEFAULT_REALISM = "ideal"


def parse_realism(text: str) -> Realism:
    """A profile from ``NAME[,-EFFECT...]``; ValueError in one line naming what is wrong."""
    parts = [part.strip() for part in text.split(",")]
    name, off = parts[0], parts[1:]
    if name not in PROFILES:
        raise ValueError(f"realism profile {name!r} is not one of {', '.join(PROFILES)}")
    bad = [part for part in off if not part.startswith("-")]
    if bad:
        raise ValueError(f"realism {text!r}: {bad[0]!r} must be -EFFECT, one of {', '.join(EFFECTS)}")
    profile = PROFILES[name]
    return profile.without(*(part[1:] for part in off)) if off else profile


def with_rangers(config: ControllerConfig, realism: Realism) -> ControllerConfig:
    """config with what it says of these rangers, this gyro and these motors: the beam's
    half-angle, the frames that confirm an opening (actors.controller.echoes) where echoes are
    lost or held, the yaw corrected from the walls (actors.controller.heading) where the gyro
    wanders, and the wheel trim learnt (actors.controller.motion) where the wheel gains spread."""
    confirm = CONFIRM_FRAMES if realism.echo_loss > 0.0 or realism.echo_cycle_s > 0.0 else 1
    wanders = realism.gyro_bias_deg_s > 0.0 or realism.gyro_drift_deg_s_per_sqrt_s > 0.0
    return msgspec.structs.replace(config, beam_half_angle_deg=realism.beam_half_angle_deg, confirm_frames=confirm,
                                   wall_heading=wanders, wheel_trim=realism.wheel_gain_spread > 0.0)


def make_realistic(kind: str, *, world: World, realism: Realism, seed: int = 0, noise_sigma_m: float = 0.0,
                   gui: bool = False, model: RobotModel = FREENOVE_4WD) -> BodyCore:
    """A simulated body of ``kind`` under ``realism``: the plain core when the profile is ideal."""
    body = get_body(kind)
    if realism.ideal:
        return body.make(world=world, noise_sigma_m=noise_sigma_m, seed=seed, gui=gui)
    if not body.simulated:
        raise ValueError(f"--realism needs a simulated body, not --body {kind}")
    rng = np.random.default_rng([seed, 0x5EA1])
    gains = tuple(float(g) for g in 1.0 + rng.uniform(-realism.wheel_gain_spread, realism.wheel_gain_spread, 4))
    core: BodyCore
    if kind == "pybullet":
        from actors.body.pybullet_sim import PyBulletSim

        core = PyBulletSim(world=world, model=model, gui=gui, noise_sigma_m=noise_sigma_m, seed=seed,
                           wheel_gains=(gains[0], gains[1], gains[2], gains[3]),
                           tyre_mu_long=realism.tyre_mu_long, tyre_mu_lat=realism.tyre_mu_lat)
        side_gains = (1.0, 1.0)
    else:
        core = body.make(world=world, noise_sigma_m=noise_sigma_m, seed=seed, gui=gui)
        side_gains = ((gains[0] + gains[1]) / 2.0, (gains[2] + gains[3]) / 2.0)
    return RealisticBody(core=core, world=world, realism=realism, seed=seed, model=model, side_gains=side_gains,
                         spin_efficiency=1.0 if kind == "pybullet" else realism.spin_efficiency)


class RealisticBody(WrappedCore):
    """A simulated body core seen through the car's rangers, gyro, motors and command link."""

    def __init__(self, *, core: BodyCore, world: World, realism: Realism, seed: int = 0,
                 model: RobotModel = FREENOVE_4WD, side_gains: tuple[float, float] = (1.0, 1.0),
                 spin_efficiency: float = 1.0) -> None:
        super().__init__(core=core)
        self._r = realism
        self._model = model
        self._boxes = np.asarray(world.wall_boxes, dtype=np.float64).reshape(-1, 4)
        self._rng = np.random.default_rng([seed, 0xCA7])
        self._side_gains = side_gains
        self._spin = spin_efficiency
        mounts = [model.sensor(name) for name in SENSOR_ORDER]
        self._mounts = np.array([(m.x_m, m.y_m, m.yaw_rad) for m in mounts])
        half = math.radians(realism.beam_half_angle_deg)
        self._offsets = np.linspace(-half, half, BEAM_RAYS) if half > 0.0 else np.zeros(1)
        self._cos_max = math.cos(math.radians(realism.max_incidence_deg))
        self._held: list[float | None] = [None, None, None]
        self._fired = [-math.inf, -math.inf, -math.inf]
        """The robot time each ranger was last fired."""
        self._last_pose: tuple[float, float, float, float] | None = None
        self._bias = float(self._rng.uniform(-realism.gyro_bias_deg_s, realism.gyro_bias_deg_s))
        self._yaw_error_deg = 0.0
        self._queue: deque[tuple[float, tuple[float, float]]] = deque()
        self._acting: tuple[float, float] = (0.0, 0.0)
        self._last_arrival_s = 0.0

    # --- sensing ------------------------------------------------------------------------

    def sense(self) -> SensorReading:
        """The rangers (their firing slots and beams), the gyro heading and the core's gate."""
        reading = self._core.sense()
        truth = self._truth()
        t_s = self._core.time_s
        yaw_deg = wrap_deg(truth.yaw_deg + self._yaw_error_deg + self._draw(self._r.gyro_noise_deg))
        if not self._r.senses:
            return SensorReading(front_m=reading.front_m, left_m=reading.left_m, right_m=reading.right_m,
                                 yaw_deg=yaw_deg, gate=reading.gate)
        pose = (t_s, truth.x_m, truth.y_m, math.radians(truth.yaw_deg))
        previous = self._last_pose or pose
        for k in range(3):
            for fire_s in self._firings(k, t_s):
                self._held[k] = self._measure(k, _between(previous, pose, fire_s))
        self._last_pose = pose
        lo, hi = self._model.sensor_min_m, self._model.sensor_max_m
        front, left, right = (d if d is not None and lo <= d <= hi else None for d in self._held)
        return SensorReading(front_m=front, left_m=left, right_m=right, yaw_deg=yaw_deg, gate=reading.gate)

    def _firings(self, k: int, t_s: float) -> list[float]:
        """The times ranger k was fired since its last firing, up to t_s (its latest only)."""
        cycle = self._r.echo_cycle_s
        if cycle <= 0.0:
            self._fired[k] = t_s
            return [t_s]
        slot = cycle * k / 3.0
        n = math.floor((t_s - slot) / cycle + 1e-9)
        fire_s = n * cycle + slot
        if fire_s < 0.0 or fire_s <= self._fired[k] + 1e-9:
            return [] if self._fired[k] > -math.inf else [max(fire_s, 0.0)]
        self._fired[k] = fire_s
        return [fire_s]

    def _measure(self, k: int, pose: tuple[float, float, float]) -> float | None:
        """One measurement of ranger k from the robot pose (x, y, yaw): None when no echo."""
        r = self._r
        if r.echo_loss > 0.0 and self._rng.random() < r.echo_loss:
            return None
        x, y, yaw = pose
        mx, my, myaw = self._mounts[k]
        c, s = math.cos(yaw), math.sin(yaw)
        ox, oy = x + mx * c - my * s, y + mx * s + my * c
        dist = beam_range_m(self._boxes, ox, oy, yaw + myaw + self._offsets, self._cos_max)
        if not math.isfinite(dist):
            return None
        sigma = r.noise_floor_m + r.noise_fraction * dist
        if sigma > 0.0:
            dist += float(self._rng.normal(0.0, sigma))
        return dist if r.range_min_m <= dist <= r.range_max_m else None

    def _draw(self, sigma: float) -> float:
        return float(self._rng.normal(0.0, sigma)) if sigma > 0.0 else 0.0

    # --- acting -------------------------------------------------------------------------

    def apply(self, left_rad_s: float, right_rad_s: float) -> None:
        """Send the command over the link; the core runs the period with what has arrived."""
        r = self._r
        t_s, dt = self._core.time_s, self._core.dt_s
        if r.latency_s > 0.0 or r.latency_jitter_s > 0.0:
            delay = max(0.0, r.latency_s + self._draw(r.latency_jitter_s))
            arrival = max(t_s + delay, self._last_arrival_s)  # the link keeps the order
            self._last_arrival_s = arrival
            self._queue.append((arrival, (left_rad_s, right_rad_s)))
            left, right = self._link_average(t_s, t_s + dt)
        else:
            left, right = left_rad_s, right_rad_s
        left, right = self._motor(left, right, t_s)
        self._core.apply(left, right)
        self._gyro(dt)

    def _link_average(self, t0: float, t1: float) -> tuple[float, float]:
        """The mean command acting over [t0, t1]: the wheels follow each command as it arrives."""
        total_l = total_r = 0.0
        t = t0
        while self._queue and self._queue[0][0] <= t1:
            arrival, command = self._queue.popleft()
            start = max(arrival, t0)
            total_l += self._acting[0] * (start - t)
            total_r += self._acting[1] * (start - t)
            t, self._acting = start, command
        total_l += self._acting[0] * (t1 - t)
        total_r += self._acting[1] * (t1 - t)
        return total_l / (t1 - t0), total_r / (t1 - t0)

    def _motor(self, left: float, right: float, t_s: float) -> tuple[float, float]:
        """The wheel speeds the motors give: slip, dead band, per-side gain, battery sag."""
        r = self._r
        if self._spin != 1.0:
            mean, half = (left + right) / 2.0, (right - left) / 2.0 * self._spin
            left, right = mean - half, mean + half
        sag = max(0.0, 1.0 - r.battery_sag_per_s * t_s)
        out = []
        for speed, gain in zip((left, right), self._side_gains):
            out.append(0.0 if abs(speed) < r.dead_band_rad_s else speed * gain * sag)
        return out[0], out[1]

    def _gyro(self, dt: float) -> None:
        """The heading error grows by the bias (which wanders) over one period."""
        r = self._r
        if r.gyro_drift_deg_s_per_sqrt_s > 0.0:
            self._bias += self._draw(r.gyro_drift_deg_s_per_sqrt_s * math.sqrt(dt))
        self._yaw_error_deg += self._bias * dt

    # --- the rest of the core -------------------------------------------------------------

    def _truth(self) -> GroundTruth:
        truth = self._core.truth()
        if truth is None:
            raise ValueError("a realism profile needs a simulated body (one with a ground truth)")
        return truth


def _between(a: tuple[float, float, float, float], b: tuple[float, float, float, float],
             t_s: float) -> tuple[float, float, float]:
    """The pose at t_s, linearly between the timed poses a and b (t, x, y, yaw)."""
    if b[0] <= a[0]:
        return b[1], b[2], b[3]
    f = min(1.0, max(0.0, (t_s - a[0]) / (b[0] - a[0])))
    dyaw = math.remainder(b[3] - a[3], math.tau)
    return a[1] + f * (b[1] - a[1]), a[2] + f * (b[2] - a[2]), a[3] + f * dyaw


def beam_range_m(boxes: np.ndarray, ox: float, oy: float, angles: np.ndarray, cos_max: float) -> float:
    """The nearest echo along a fan of rays from (ox, oy): per ray the nearest wall face met
    within the incidence limit (a steeper face lets the ray on to the next one), then the
    nearest over the fan; inf when no ray comes back."""
    if len(boxes) == 0:
        return math.inf
    dx, dy = np.cos(angles)[:, None], np.sin(angles)[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        tx1, tx2 = (boxes[:, 0] - ox) / dx, (boxes[:, 2] - ox) / dx
        ty1, ty2 = (boxes[:, 1] - oy) / dy, (boxes[:, 3] - oy) / dy
    inside_x = (boxes[:, 0] <= ox) & (ox <= boxes[:, 2])
    inside_y = (boxes[:, 1] <= oy) & (oy <= boxes[:, 3])
    xn = np.where(dx == 0.0, np.where(inside_x, -np.inf, np.inf), np.minimum(tx1, tx2))
    xf = np.where(dx == 0.0, np.where(inside_x, np.inf, -np.inf), np.maximum(tx1, tx2))
    yn = np.where(dy == 0.0, np.where(inside_y, -np.inf, np.inf), np.minimum(ty1, ty2))
    yf = np.where(dy == 0.0, np.where(inside_y, np.inf, -np.inf), np.maximum(ty1, ty2))
    near, far = np.maximum(xn, yn), np.minimum(xf, yf)
    hit = (near <= far) & (far >= 0.0) & (near >= 0.0)
    # the face met is the x face when the x slab is entered last; its normal is along x
    cos_inc = np.where(xn >= yn, np.abs(dx), np.abs(dy))
    echo = hit & (cos_inc >= cos_max)
    dist = np.where(echo, near, np.inf).min()
    return float(dist)

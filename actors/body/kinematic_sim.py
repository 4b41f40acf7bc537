"""The kinematic body's core: exact skid-steer kinematics in a maze world, no physics.

Fast and deterministic, where strategies are developed and tested. One ``apply``
integrates one control period along the exact arc of the commanded twist (rotation in place
stays in place). A move that would make the footprint overlap a wall is refused: the robot
stays at its last free pose and a contact event is counted — never pushed through a wall.
Sensors ray-cast from the mounts of the shared robot model; readings outside the sensor window
are None ("open"). No Zenoh here: the body actor wraps this class.
"""

from __future__ import annotations

import math

import numpy as np

from actors.body.readings import ControlClock, GroundTruth, SensorReading
from world.enums import wrap_deg
from world.robot_model import FREENOVE_4WD, RobotModel
from world.geometry import World
from world.raycast import (Box, Corners, bounds_overlap, box_rows, boxes_near, footprint_corners, footprint_floats, ray_distance,
                           rect_overlaps, yaw_cos_sin)

_CACHE_MOVE_M = 0.5
"""The neighbourhood of wall boxes is refreshed once the robot has moved this far from where
it was gathered; it holds every box that a sensor or the footprint can reach meanwhile."""


class KinematicSim(ControlClock):
    """A robot of ``model`` in ``world``: sense, apply wheel speeds, read the ground truth."""

    def __init__(
        self,
        *,
        world: World,
        model: RobotModel = FREENOVE_4WD,
        noise_sigma_m: float = 0.0,
        seed: int = 0,
    ) -> None:
        if not noise_sigma_m >= 0.0:
            raise ValueError(f"noise_sigma_m={noise_sigma_m} must be >= 0")
        self._world = world
        self._model = model
        self._sigma = noise_sigma_m
        self._rng = np.random.default_rng(seed)
        self._x, self._y, self._yaw = world.start_pose
        self._periods = 0
        self._distance_m = 0.0
        self._contacts = 0
        self._in_contact = False
        mounts = model.sensors
        names = [m.name for m in mounts]
        self._order = [names.index(n) for n in ("front", "left", "right")]
        self._mount_x = [float(m.x_m) for m in mounts]
        self._mount_y = [float(m.y_m) for m in mounts]
        self._mount_yaw = np.array([m.yaw_rad for m in mounts])
        self._gate = box_rows(world.gate_box)
        self._trig_yaw = math.nan
        self._trig_rays: tuple[list[float], list[float]] = ([], [])
        self._trig_yaw_cos_sin = (math.nan, math.nan)
        self._footprint = self._footprint_at(self._x, self._y, self._yaw)
        """The corners at the current pose (those of the last move let through)."""
        self._cast_range_m = model.sensor_max_m + 6.0 * noise_sigma_m
        reach = max(math.hypot(m.x_m, m.y_m) for m in mounts) + self._cast_range_m
        body_radius_m = math.hypot(model.length_m, model.width_m) / 2.0
        self._near_radius_m = max(reach, body_radius_m) + _CACHE_MOVE_M
        self._refresh_boxes()

    def sense(self) -> SensorReading:
        """The sensors at the current pose."""
        c, s = math.cos(self._yaw), math.sin(self._yaw)
        cosines, sines = self._trig(self._yaw)[0]
        x, y, near, cast_m = self._x, self._y, self._near_rows, self._cast_range_m
        dist = [ray_distance(near, x + mx * c - my * s, y + mx * s + my * c, ca, sa, cast_m)
                for mx, my, ca, sa in zip(self._mount_x, self._mount_y, cosines, sines)]
        if self._sigma > 0.0:
            dist = [d + n for d, n in zip(dist, self._rng.normal(0.0, self._sigma, size=len(dist)).tolist())]
        lo, hi = self._model.sensor_min_m, self._model.sensor_max_m
        front, left, right = (dist[k] if lo <= dist[k] <= hi else None for k in self._order)
        gate = bounds_overlap(self._gate, self._footprint) and bool(
            rect_overlaps(self._world.gate_box, self._corners(self._x, self._y, self._yaw))[0])
        return SensorReading(front_m=front, left_m=left, right_m=right, yaw_deg=wrap_deg(math.degrees(self._yaw)), gate=gate)

    def apply(self, left_rad_s: float, right_rad_s: float) -> None:
        """Integrate one control period of these wheel speeds; refuse a move into a wall."""
        v, w = self._model.body_twist(left_rad_s, right_rad_s)
        dt = self._model.control_period_s
        half = w * dt / 2.0
        chord = v * dt * (math.sin(half) / half if half != 0.0 else 1.0)
        x = self._x + chord * math.cos(self._yaw + half)
        y = self._y + chord * math.sin(self._yaw + half)
        yaw = math.remainder(self._yaw + w * dt, math.tau)
        self._periods += 1
        footprint = self._footprint_at(x, y, yaw)
        if bounds_overlap(self._near_rows, footprint) and rect_overlaps(self._near, self._corners(x, y, yaw)).any():
            if not self._in_contact:
                self._contacts += 1
            self._in_contact = True
            return
        self._in_contact = False
        self._x, self._y, self._yaw = x, y, yaw
        self._footprint = footprint
        self._distance_m += abs(v) * dt
        if math.hypot(x - self._near_at[0], y - self._near_at[1]) > _CACHE_MOVE_M:
            self._refresh_boxes()

    def truth(self) -> GroundTruth:
        """The pose now, the distance travelled and the wall contacts."""
        return GroundTruth(x_m=self._x, y_m=self._y, yaw_deg=wrap_deg(math.degrees(self._yaw)), distance_m=self._distance_m,
                           contacts=self._contacts, in_contact=self._in_contact)

    def close(self) -> None:
        """Nothing to release (the BodyCore protocol of actors.body.registry)."""

    def _corners(self, x: float, y: float, yaw: float) -> np.ndarray:
        return footprint_corners(x, y, yaw, self._model.length_m, self._model.width_m)

    def _trig(self, yaw: float) -> tuple[tuple[list[float], list[float]], tuple[float, float]]:
        """numpy's cosines and sines of the rays' angles and of the yaw, kept while the yaw holds
        (driving straight on): the same floats as computed anew. A zero yaw is never kept (its
        sign matters to the sine)."""
        if yaw != self._trig_yaw or yaw == 0.0:
            angles = yaw + self._mount_yaw
            self._trig_rays = (np.cos(angles).tolist(), np.sin(angles).tolist())
            self._trig_yaw_cos_sin = yaw_cos_sin(yaw)
            self._trig_yaw = yaw
        return self._trig_rays, self._trig_yaw_cos_sin

    def _footprint_at(self, x: float, y: float, yaw: float) -> Corners:
        c, s = self._trig(yaw)[1]
        return footprint_floats(x, y, c, s, self._model.length_m, self._model.width_m)

    def _refresh_boxes(self) -> None:
        self._near_at = (self._x, self._y)
        self._near = boxes_near(self._world.wall_boxes, self._x, self._y, self._near_radius_m)
        self._near_rows: list[Box] = box_rows(self._near)

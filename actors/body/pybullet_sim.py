"""The PyBullet body's core: the Freenove 4WD URDF driving in a physics maze.

Same interface as :class:`actors.body.kinematic_sim.KinematicSim`, so the body actor drives
either. The physics is always headless (``p.DIRECT``); ``gui`` opens a window on a copy of the
scene that follows the car. Every call names its ``physicsClientId``, so several simulations
can live in one process. Deterministic: the same inputs give the same outputs bit for bit,
with a window or without.

Wheels: the four joints run in velocity control at the commanded rad/s with a torque limit.
Wheel-floor friction is a tyre model applied here, not Bullet's: Bullet's Featherstone
contacts use a friction pyramid along *world* axes (btPlaneSpace1 of the contact normal), which
makes a skid-steer car spin 20x slower at the compass headings than at 45 degrees and slide
off its line. The floor is frictionless for Bullet; each physics step every wheel in contact
gets a Coulomb force from its contact-point slip, with a lower lateral than longitudinal
coefficient (the ``TYRE_*`` constants), the same at every heading.
Walls are static rigid bodies (maximal coordinates: Bullet gives a fixed multibody per-step
work), each a compound of up to 16 wall boxes that lie close together (a tile of the maze, see
:func:`wall_tiles`): Bullet's per-step work grows with the number of bodies, so one body per
box made a 32x32 maze cost more per cell than an 8x8 one; local compounds keep the bodies few
(a sixteenth) and each one's broadphase AABB near its own part of the maze. Rays see walls only (their own collision group),
never the robot or the floor. Walls and floor collide with the robot only, not with each other:
a floor-wall pair per wall would cost every physics step.
"""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path

import numpy as np
import pybullet as p

from actors.body.readings import ControlClock, GroundTruth, SensorReading
from world.enums import wrap_deg
from world.robot_model import FREENOVE_4WD, RobotModel
from world.geometry import World
from world.raycast import bounds_overlap, box_rows, footprint_corners, footprint_floats, rect_overlaps, yaw_cos_sin

URDF_PATH = Path(__file__).with_name("freenove_4wd.urdf")
LEFT_WHEELS = ("front_left_wheel_joint", "rear_left_wheel_joint")
RIGHT_WHEELS = ("front_right_wheel_joint", "rear_right_wheel_joint")
SENSOR_LINKS = {"front": "front_sensor", "left": "left_sensor", "right": "right_sensor"}
CONE_HALF_ANGLE_RAD = math.radians(7.5)
"""Half-angle of the ray fan of one sensor when ``rays_per_sensor`` > 1 (an ultrasonic beam)."""

MOTOR_TORQUE_NM = 0.15
"""Torque limit of each wheel motor; above the largest tyre force times the wheel radius, so
the motors always hold the commanded speed against the floor."""
TYRE_MU_LONG = 1.0
TYRE_MU_LAT = 0.1
"""Rubber on a smooth floor rolls forward with full grip and scrubs sideways easily: with 0.1
a spin in place turns at about 0.88 of the kinematic yaw rate (skid-steer slip)."""
TYRE_SLIP_EPS_M_S = 0.05
"""Below this slip speed friction is viscous (regularised Coulomb): stable at 240 Hz."""
SETTLE_STEPS = 48
"""Physics steps (0.2 s) to let the car settle on its wheels before robot time 0."""

MAX_BOXES_PER_WALL_BODY = 16
"""PyBullet's limit on the children of one compound shape (MAX_COMPOUND_COLLISION_SHAPES):
createCollisionShapeArray given more drops the rest without a word (20) or crashes the
process (29, pybullet 3.2.7), so no larger array is ever passed to it."""

WALL_COLLISION_GROUP = 0x8
"""Collision group of the walls; rays are cast with this mask. Walls collide with dynamic
bodies (Bullet's default group 1) only, not with each other or the floor."""
_DYNAMIC_GROUP = 0x1
_FLOOR_GROUP = 0x2
_RAY_BATCH = 4096
"""Rays per rayTestBatch call when checking the walls (PyBullet caps a batch's size)."""
_DROP_M = 0.0005
"""The car is placed this far above the floor and settles onto its wheels."""
_WALL_RGBA = (0.55, 0.55, 0.6, 1.0)
_FLOOR_RGBA = (0.85, 0.85, 0.8, 1.0)
_GATE_RGBA = (0.1, 0.8, 0.2, 0.4)
_GUI_FRAME_US = 50_000
"""The window draws at most one frame per control period (20 Hz): left to itself it draws every
4 ms, and with software rendering each frame takes the whole of a core. PyBullet's option is
called ``minGraphicsUpdateTimeMs`` but counts microseconds (and above 100000 never draws)."""
_CAMERA_DISTANCE_M = 1.0
_CAMERA_PITCH_DEG = -55.0


class PyBulletSim(ControlClock):
    """A Freenove 4WD in ``world`` under PyBullet physics: sense, apply wheel speeds, truth."""

    def __init__(
        self,
        *,
        world: World,
        model: RobotModel = FREENOVE_4WD,
        gui: bool = False,
        noise_sigma_m: float = 0.0,
        seed: int = 0,
        rays_per_sensor: int = 1,
        wall_height_m: float = 0.2,
        wheel_gains: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0),
        tyre_mu_long: float = TYRE_MU_LONG,
        tyre_mu_lat: float = TYRE_MU_LAT,
    ) -> None:
        if not noise_sigma_m >= 0.0:
            raise ValueError(f"noise_sigma_m={noise_sigma_m} must be >= 0")
        if not (rays_per_sensor >= 1 and int(rays_per_sensor) == rays_per_sensor):
            raise ValueError(f"rays_per_sensor={rays_per_sensor} must be an integer >= 1")
        if not (len(wheel_gains) == 4 and all(0.0 < g < 2.0 for g in wheel_gains)):
            raise ValueError(f"wheel_gains={wheel_gains} must be four factors in (0, 2)")
        if not (tyre_mu_long > 0.0 and tyre_mu_lat > 0.0):
            raise ValueError(f"tyre_mu_long={tyre_mu_long}, tyre_mu_lat={tyre_mu_lat} must be > 0")
        self._gains = tuple(float(g) for g in wheel_gains)
        """Speed gain of each wheel: front left, rear left, front right, rear right."""
        self._mu_long, self._mu_lat = float(tyre_mu_long), float(tyre_mu_lat)
        if gui and sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
            # p.connect(p.GUI) would end the whole process ("cannot connect to X server")
            raise RuntimeError("gui=True needs a display, but DISPLAY is not set (run headless or under Xvfb)")
        self._model = model
        self._world = world
        self._sigma = noise_sigma_m
        self._rng = np.random.default_rng(seed)
        # the window first: a GUI client connected after a DIRECT one ignores camera resets
        self._window: int = p.connect(p.GUI, options=f"--minGraphicsUpdateTimeMs={_GUI_FRAME_US}") if gui else -1
        if gui and self._window < 0:
            raise RuntimeError("pybullet could not open its window (only one GUI connection per process)")
        self._cid: int = p.connect(p.DIRECT)
        if self._cid < 0:
            self.close()
            raise RuntimeError("pybullet could not connect")
        try:
            p.setGravity(0.0, 0.0, -9.81, physicsClientId=self._cid)
            # the default residual threshold (1e-7) stops the solver early enough that wheels
            # held at 0 rad/s creep (0.2 mm in 50 s); 1e-10 leaves 7 um
            p.setPhysicsEngineParameter(
                fixedTimeStep=1.0 / model.physics_hz, numSubSteps=0, deterministicOverlappingPairs=1,
                solverResidualThreshold=1e-10, physicsClientId=self._cid,
            )
            self._floor = self._make_floor(self._cid)
            self._load_robot(wall_height_m)
            boxes = np.asarray(world.wall_boxes, dtype=np.float64).reshape(-1, 4)
            self._walls, self._wall_rows = self._make_walls(boxes, wall_height_m, self._cid)
            self._check_walls(boxes, list(self._wall_rows), list(self._walls), wall_height_m)
            self._wall_set = frozenset(self._walls)
            self._make_gate(self._cid)
            if gui:
                self._show_scene(boxes, wall_height_m)
        except BaseException:
            self.close()
            raise
        self._cast_m = model.sensor_max_m + 6.0 * noise_sigma_m
        rays = int(rays_per_sensor)
        offsets = np.linspace(-CONE_HALF_ANGLE_RAD, CONE_HALF_ANGLE_RAD, rays) if rays > 1 else np.zeros(1)
        self._ray_offsets = list(zip(np.cos(offsets).tolist(), np.sin(offsets).tolist()))
        """(cos, sin) of each ray's angle off its sensor's axis."""
        self._gate = box_rows(world.gate_box)
        self._periods = 0
        self._settle()
        self._x, self._y, self._yaw = self._pose()
        self._distance_m = 0.0
        self._contacts = 0
        self._in_contact = False
        if self._window >= 0:
            self._show()

    # --- the BodyCore interface -----------------------------------------------------------

    @property
    def client_id(self) -> int:
        """The PyBullet physics client of this simulation (for inspection tools and tests)."""
        return self._cid

    @property
    def window_client_id(self) -> int | None:
        """The PyBullet GUI client that shows the simulation (``gui``), else None."""
        return self._window if self._window >= 0 else None

    @property
    def wall_body_ids(self) -> tuple[int, ...]:
        """The Bullet bodies of the walls, one per tile (a compound of nearby wall boxes).

        A contact with any of them is a wall contact; ``wall_body_rows`` says which boxes each holds.
        """
        return self._walls

    @property
    def wall_body_rows(self) -> tuple[tuple[int, ...], ...]:
        """For each of ``wall_body_ids``, the rows of ``world.wall_boxes`` it holds, ascending.

        Every row is in exactly one body; a body's children are its rows in this order.
        """
        return self._wall_rows

    def sense(self) -> SensorReading:
        """The sensors at the current pose."""
        # computeForwardKinematics: the cached link frames lag the base by one physics step
        states = p.getLinkStates(self._robot, self._sensor_links, computeForwardKinematics=1, physicsClientId=self._cid)
        froms, tos = [], []
        cast_m = self._cast_m
        for state in states:
            origin = ox, oy, oz = state[4]
            m = p.getMatrixFromQuaternion(state[5], physicsClientId=self._cid)
            # each ray's direction: the link's rotation applied to (cos, sin, 0) of its offset
            for c, s in self._ray_offsets:
                froms.append(origin)
                tos.append((ox + (m[0] * c + m[1] * s) * cast_m, oy + (m[3] * c + m[4] * s) * cast_m,
                            oz + (m[6] * c + m[7] * s) * cast_m))
        hits = p.rayTestBatch(froms, tos, collisionFilterMask=WALL_COLLISION_GROUP, physicsClientId=self._cid)
        n = len(self._ray_offsets)
        fractions = [h[2] if h[0] >= 0 else math.inf for h in hits]
        dist = [min(fractions[k:k + n]) * cast_m for k in range(0, len(fractions), n)]
        if self._sigma > 0.0:
            dist = [d + e for d, e in zip(dist, self._rng.normal(0.0, self._sigma, size=len(dist)).tolist())]
        lo, hi = self._model.sensor_min_m, self._model.sensor_max_m
        front, left, right = (d if lo <= d <= hi else None for d in dist)
        x, y, yaw = self._x, self._y, self._yaw  # the pose the last apply (or the settling) left
        corners = footprint_floats(x, y, *yaw_cos_sin(yaw), self._model.length_m, self._model.width_m)
        gate = bounds_overlap(self._gate, corners) and bool(
            rect_overlaps(self._world.gate_box, footprint_corners(x, y, yaw, self._model.length_m, self._model.width_m))[0])
        return SensorReading(front_m=front, left_m=left, right_m=right, yaw_deg=wrap_deg(math.degrees(yaw)), gate=gate)

    def apply(self, left_rad_s: float, right_rad_s: float) -> None:
        """Run one control period (an integer number of physics steps) at these wheel speeds."""
        if not (math.isfinite(left_rad_s) and math.isfinite(right_rad_s)):
            raise ValueError(f"wheel speeds must be finite, got left={left_rad_s} right={right_rad_s}")
        self._drive(left_rad_s, right_rad_s, self._model.physics_steps_per_control)
        self._periods += 1
        x, y, yaw = self._pose()
        self._distance_m += math.hypot(x - self._x, y - self._y)
        self._x, self._y, self._yaw = x, y, yaw
        touching = any(c[2] in self._wall_set for c in p.getContactPoints(bodyA=self._robot, physicsClientId=self._cid))
        if touching and not self._in_contact:
            self._contacts += 1
        self._in_contact = touching
        if self._window >= 0:
            self._show()

    def truth(self) -> GroundTruth:
        """The pose now, the distance travelled and the wall contacts."""
        return GroundTruth(x_m=self._x, y_m=self._y, yaw_deg=wrap_deg(math.degrees(self._yaw)), distance_m=self._distance_m,
                           contacts=self._contacts, in_contact=self._in_contact)

    def close(self) -> None:
        """Disconnect from the physics server and close the window (idempotent)."""
        for cid in (self._window, self._cid):
            if cid >= 0:
                p.disconnect(physicsClientId=cid)
        self._window = self._cid = -1

    def render(self, *, width_px: int = 320, height_px: int = 240) -> np.ndarray:
        """An RGB image (height, width, 3) uint8 from a camera behind the robot; no display needed."""
        x, y, yaw = self._pose()
        view = p.computeViewMatrixFromYawPitchRoll(
            (x, y, 0.0), _CAMERA_DISTANCE_M, math.degrees(yaw) - 90.0, _CAMERA_PITCH_DEG, 0.0, 2,
            physicsClientId=self._cid,
        )
        proj = p.computeProjectionMatrixFOV(60.0, width_px / height_px, 0.02, 20.0, physicsClientId=self._cid)
        _, _, rgba, _, _ = p.getCameraImage(
            width_px, height_px, view, proj, renderer=p.ER_TINY_RENDERER, physicsClientId=self._cid
        )
        return np.asarray(rgba, dtype=np.uint8).reshape(height_px, width_px, 4)[:, :, :3].copy()

    # --- building the world ---------------------------------------------------------------

    def _make_floor(self, cid: int) -> int:
        """An infinite plane at z = 0 (frictionless for Bullet: the tyre model is the friction)."""
        boxes = np.asarray(self._world.wall_boxes, dtype=np.float64).reshape(-1, 4)
        lo = boxes[:, :2].min(axis=0) if len(boxes) else np.zeros(2)
        hi = boxes[:, 2:].max(axis=0) if len(boxes) else np.ones(2)
        half = (hi - lo) / 2.0 + 0.5
        centre = (hi + lo) / 2.0
        col = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=cid)
        vis = p.createVisualShape(
            p.GEOM_BOX, halfExtents=(half[0], half[1], 0.001), rgbaColor=_FLOOR_RGBA,
            visualFramePosition=(centre[0], centre[1], -0.001), physicsClientId=cid,
        )
        floor: int = p.createMultiBody(0.0, col, vis, physicsClientId=cid)
        p.changeDynamics(floor, -1, lateralFriction=0.0, spinningFriction=0.0, rollingFriction=0.0,
                         physicsClientId=cid)
        p.setCollisionFilterGroupMask(floor, -1, _FLOOR_GROUP, _DYNAMIC_GROUP, physicsClientId=cid)
        return floor

    def _make_walls(
        self, boxes: np.ndarray, height_m: float, cid: int
    ) -> tuple[tuple[int, ...], tuple[tuple[int, ...], ...]]:
        """One static compound body per tile of boxes in client cid; (body ids, rows of each).

        Each body stands at (0, 0, height_m / 2) with its boxes at their own centres as
        children, so a child's world frame is the box's exact centre. ``_check_walls`` then
        catches a body PyBullet did not build as asked.
        """
        tiles = wall_tiles(boxes)
        centres = (boxes[:, :2] + boxes[:, 2:]) / 2.0
        halves = (boxes[:, 2:] - boxes[:, :2]) / 2.0
        z = height_m / 2.0
        bodies = []
        for rows in tiles:
            n = len(rows)
            if not 1 <= n <= MAX_BOXES_PER_WALL_BODY:
                limit = MAX_BOXES_PER_WALL_BODY
                raise RuntimeError(f"a wall body of {n} boxes is beyond PyBullet's {limit} per compound")
            half = [(halves[k, 0], halves[k, 1], z) for k in rows]
            frames = [(centres[k, 0], centres[k, 1], 0.0) for k in rows]
            col = p.createCollisionShapeArray(
                [p.GEOM_BOX] * n, halfExtents=half, collisionFramePositions=frames, physicsClientId=cid
            )
            vis = p.createVisualShapeArray(
                [p.GEOM_BOX] * n, halfExtents=half, visualFramePositions=frames, rgbaColors=[_WALL_RGBA] * n,
                physicsClientId=cid,
            )
            if col < 0 or vis < 0:
                raise RuntimeError(f"pybullet could not create the shapes of wall boxes {list(rows)}")
            body = p.createMultiBody(0.0, col, vis, basePosition=(0.0, 0.0, z), useMaximalCoordinates=True,
                                     physicsClientId=cid)
            p.setCollisionFilterGroupMask(body, -1, WALL_COLLISION_GROUP, _DYNAMIC_GROUP, physicsClientId=cid)
            bodies.append(body)
        p.syncBodyInfo(physicsClientId=cid)
        return tuple(bodies), tuple(tiles)

    def _check_walls(self, boxes: np.ndarray, tiles: list[tuple[int, ...]], bodies: list[int], height_m: float) -> None:
        """Refuse walls PyBullet did not build as asked, one line naming the box: each body's visual
        children are its boxes, its AABB is their union, and a vertical ray onto each box's centre
        hits a wall top there."""
        cid = self._cid
        owner = np.empty(len(boxes), dtype=np.int64)
        for rows, body in zip(tiles, bodies):
            owner[list(rows)] = body
            visuals = p.getVisualShapeData(body, physicsClientId=cid)
            if len(visuals) != len(rows):
                raise RuntimeError(f"pybullet made {len(visuals)} of the {len(rows)} wall boxes {list(rows)}")
            for k, shape in zip(rows, visuals):
                size, (x, y, _) = shape[3], shape[5]
                made = (x - size[0] / 2.0, y - size[1] / 2.0, x + size[0] / 2.0, y + size[1] / 2.0)
                if not np.allclose(made, boxes[k], atol=1e-9):
                    raise RuntimeError(f"wall box {k} {boxes[k].tolist()} was not created as asked")
            # getCollisionShapeData does not answer for maximal-coordinate bodies: their AABB does
            lo, hi = p.getAABB(body, physicsClientId=cid)
            union = (*boxes[list(rows), :2].min(axis=0), *boxes[list(rows), 2:].max(axis=0))
            if not np.allclose((*lo[:2], *hi[:2]), union, atol=1e-9):
                raise RuntimeError(f"the wall body of boxes {list(rows)} does not span them")
        centres = (boxes[:, :2] + boxes[:, 2:]) / 2.0
        for start in range(0, len(boxes), _RAY_BATCH):
            batch = centres[start:start + _RAY_BATCH]
            hits = p.rayTestBatch([(x, y, height_m + 1.0) for x, y in batch], [(x, y, -1.0) for x, y in batch],
                                  collisionFilterMask=WALL_COLLISION_GROUP, physicsClientId=cid)
            for k, (x, y), hit in zip(range(start, len(boxes)), batch, hits):
                # the box's own body, or (overlapping boxes) that of another box around its centre
                around = (boxes[:, 0] < x) & (x < boxes[:, 2]) & (boxes[:, 1] < y) & (y < boxes[:, 3])
                if hit[0] not in owner[around] or abs(hit[3][2] - height_m) > 1e-9:
                    raise RuntimeError(f"wall box {k} {boxes[k].tolist()} cannot be hit by a ray")

    def _make_gate(self, cid: int) -> None:
        """A translucent marker of the exit gate (visual only: the gate is tested on the pose)."""
        g = np.asarray(self._world.gate_box, dtype=np.float64)
        vis = p.createVisualShape(
            p.GEOM_BOX, halfExtents=((g[2] - g[0]) / 2.0, (g[3] - g[1]) / 2.0, 0.002), rgbaColor=_GATE_RGBA,
            physicsClientId=cid,
        )
        p.createMultiBody(0.0, -1, vis, basePosition=((g[0] + g[2]) / 2.0, (g[1] + g[3]) / 2.0, 0.002),
                          physicsClientId=cid)

    def _show_scene(self, boxes: np.ndarray, wall_height_m: float) -> None:
        """The window's scene: a copy of the physics' that is only drawn, never stepped; the car in it
        takes the pose of the simulated one after every period. The physics stays in the DIRECT
        client (a window costs it nothing and changes nothing), as each call to a GUI client
        waits on the window's thread."""
        view = self._window
        p.configureDebugVisualizer(p.COV_ENABLE_RENDERING, 0, physicsClientId=view)
        p.configureDebugVisualizer(p.COV_ENABLE_GUI, 0, physicsClientId=view)
        p.configureDebugVisualizer(p.COV_ENABLE_SHADOWS, 0, physicsClientId=view)
        self._make_floor(view)
        self._make_walls(boxes, wall_height_m, view)
        self._make_gate(view)
        self._window_robot = p.loadURDF(str(URDF_PATH), physicsClientId=view)
        p.configureDebugVisualizer(p.COV_ENABLE_RENDERING, 1, physicsClientId=view)

    def _show(self) -> None:
        """Put the window's car where the simulated one is, the camera behind it."""
        position, orientation = p.getBasePositionAndOrientation(self._robot, physicsClientId=self._cid)
        p.resetBasePositionAndOrientation(self._window_robot, position, orientation, physicsClientId=self._window)
        p.resetDebugVisualizerCamera(_CAMERA_DISTANCE_M, math.degrees(self._yaw) - 90.0, _CAMERA_PITCH_DEG,
                                     (self._x, self._y, 0.0), physicsClientId=self._window)

    def _load_robot(self, wall_height_m: float) -> None:
        """Load the URDF, check it against the model, place it exactly at the start pose."""
        cid = self._cid
        z = self._model.wheel_radius_m + _DROP_M
        self._robot = p.loadURDF(str(URDF_PATH), basePosition=(0.0, 0.0, z), physicsClientId=cid)
        links = {}
        for j in range(p.getNumJoints(self._robot, physicsClientId=cid)):
            info = p.getJointInfo(self._robot, j, physicsClientId=cid)
            links[info[1].decode()] = j
            links[info[12].decode()] = j  # the child link has the joint's index
        self._left = [links[n] for n in LEFT_WHEELS]
        self._right = [links[n] for n in RIGHT_WHEELS]
        self._wheels = self._left + self._right
        self._sensor_links = [links[SENSOR_LINKS[n]] for n in ("front", "left", "right")]
        sensor_z = self._check_model()
        if not wall_height_m > sensor_z:
            raise ValueError(f"wall_height_m={wall_height_m} must be above the sensors ({sensor_z:.3f} m)")
        inertial_pos, inertial_orn = p.getDynamicsInfo(self._robot, -1, physicsClientId=cid)[3:5]
        if any(abs(a - b) > 1e-9 for a, b in zip(inertial_orn, (0.0, 0.0, 0.0, 1.0))):
            raise ValueError(f"{URDF_PATH.name}: base_link's inertial frame must not be rotated")
        self._inertial = tuple(float(v) for v in inertial_pos)
        # the base's pose is its centre of mass; set it in double precision (loadURDF is single)
        x, y, yaw = self._world.start_pose
        quat = (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))
        ox, oy, oz = _rotate(quat, self._inertial)
        p.resetBasePositionAndOrientation(self._robot, (x + ox, y + oy, z + oz), quat, physicsClientId=cid)
        p.changeDynamics(self._robot, -1, activationState=p.ACTIVATION_STATE_DISABLE_SLEEPING, physicsClientId=cid)

    def _check_model(self) -> float:
        """Refuse a URDF that disagrees with the robot model; the sensors' height above the floor.

        The robot stands at the origin facing +x, so link frames read as chassis coordinates.
        """
        cid, m = self._cid, self._model
        z = m.wheel_radius_m + _DROP_M
        chassis = p.getCollisionShapeData(self._robot, -1, physicsClientId=cid)[0][3]
        facts = [("chassis length", chassis[0], m.length_m), ("chassis width", chassis[1], m.width_m)]
        for link in self._wheels:
            pos = p.getLinkState(self._robot, link, computeForwardKinematics=1, physicsClientId=cid)[4]
            radius = p.getCollisionShapeData(self._robot, link, physicsClientId=cid)[0][3][0]
            facts += [("wheel radius", radius, m.wheel_radius_m), ("half track", abs(pos[1]), m.track_m / 2.0)]
        heights: list[float] = []
        for name, link in zip(("front", "left", "right"), self._sensor_links):
            pos, orn = p.getLinkState(self._robot, link, computeForwardKinematics=1, physicsClientId=cid)[4:6]
            mount = m.sensor(name)
            yaw = p.getEulerFromQuaternion(orn, physicsClientId=cid)[2]
            facts += [(f"{name} sensor x", pos[0], mount.x_m), (f"{name} sensor y", pos[1], mount.y_m),
                      (f"{name} sensor yaw", math.remainder(yaw - mount.yaw_rad, math.tau) + mount.yaw_rad,
                       mount.yaw_rad)]
            heights.append(pos[2] - (z - m.wheel_radius_m))
        for what, urdf, model in facts:
            if abs(urdf - model) > 1e-6:
                raise ValueError(f"{URDF_PATH.name} does not match the robot model: {what} {urdf:.6g} != {model:.6g}")
        return min(heights)

    def _settle(self) -> None:
        self._drive(0.0, 0.0, SETTLE_STEPS)

    # --- physics ----------------------------------------------------------------------------

    def _drive(self, left_rad_s: float, right_rad_s: float, steps: int) -> None:
        """Set the wheel targets and step ``steps`` times, the tyre forces before each step."""
        p.setJointMotorControlArray(
            self._robot, self._wheels, p.VELOCITY_CONTROL,
            targetVelocities=[speed * gain for speed, gain in zip(
                [left_rad_s] * len(self._left) + [right_rad_s] * len(self._right), self._gains)],
            forces=[MOTOR_TORQUE_NM] * len(self._wheels), physicsClientId=self._cid,
        )
        for _ in range(steps):
            self._tyre_forces()
            p.stepSimulation(physicsClientId=self._cid)

    def _tyre_forces(self) -> None:
        """Coulomb friction (regularised) at each wheel's contact, from its slip velocity.

        The force acts on the wheel at its lowest point, so the motor feels the load; it opposes
        the slip, with the longitudinal and lateral coefficients along the wheel's own axes. The
        normal force is the one Bullet solved in the previous step.
        """
        cid, robot = self._cid, self._robot
        normal: dict[int, float] = {}
        for c in p.getContactPoints(bodyA=robot, bodyB=self._floor, physicsClientId=cid):
            normal[c[3]] = normal.get(c[3], 0.0) + c[9]
        if not normal:
            return
        r, mu_long, mu_lat = self._model.wheel_radius_m, self._mu_long, self._mu_lat
        states = p.getLinkStates(robot, self._wheels, computeLinkVelocity=1, physicsClientId=cid)
        for link, state in zip(self._wheels, states):
            n = normal.get(link, 0.0)
            if n <= 0.0:
                continue
            (px, py, pz), (qx, qy, qz, qw), (vx, vy, _), (wx, wy, _) = state[0], state[1], state[6], state[7]
            # the wheel's axle (its y axis) on the floor, and forward = axle turned by -90 degrees
            ax, ay = 2.0 * (qx * qy - qw * qz), 1.0 - 2.0 * (qx * qx + qz * qz)
            norm = math.hypot(ax, ay)
            fx, fy = ay / norm, -ax / norm
            # velocity of the tyre's material at the contact point (r below the hub): v + w x (0, 0, -r)
            sx, sy = vx - wy * r, vy + wx * r
            s_long = sx * fx + sy * fy
            s_lat = -sx * fy + sy * fx
            k = n / max(math.hypot(s_long, s_lat), TYRE_SLIP_EPS_M_S)
            f_long, f_lat = -mu_long * s_long * k, -mu_lat * s_lat * k
            p.applyExternalForce(robot, link, (f_long * fx - f_lat * fy, f_long * fy + f_lat * fx, 0.0),
                                 (px, py, pz - r), p.WORLD_FRAME, physicsClientId=cid)

    def _pose(self) -> tuple[float, float, float]:
        """(x_m, y_m, yaw_rad) of base_link (the chassis centre), not of its centre of mass."""
        (cx, cy, _), q = p.getBasePositionAndOrientation(self._robot, physicsClientId=self._cid)
        ox, oy, _ = _rotate(q, self._inertial)  # in double precision (p.multiplyTransforms is single)
        qx, qy, qz, qw = q
        yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        return cx - ox, cy - oy, yaw


def wall_tiles(boxes: np.ndarray, *, max_boxes: int = MAX_BOXES_PER_WALL_BODY) -> list[tuple[int, ...]]:
    """The rows of ``boxes`` (N, 4: x0, y0, x1, y1) in spatially local groups of at most max_boxes.

    A k-d split of the box centres: a group with too many boxes is cut across its wider side
    into two parts sized in whole multiples of max_boxes where possible, so there are exactly
    ceil(N / max_boxes) groups, each with its centres in a compact rectangle of the maze. Deterministic (ties break
    on the other coordinate, then the row); each group lists its rows ascending.
    """
    if max_boxes < 1:
        raise ValueError(f"max_boxes={max_boxes} must be >= 1")
    centres = (np.asarray(boxes[:, :2], dtype=np.float64) + boxes[:, 2:]) / 2.0
    tiles: list[tuple[int, ...]] = []
    todo = [np.arange(len(centres))] if len(centres) else []
    while todo:
        rows = todo.pop()
        if len(rows) <= max_boxes:
            tiles.append(tuple(int(k) for k in np.sort(rows)))
            continue
        groups = -(-len(rows) // max_boxes)
        n_first = -(-len(rows) * (groups // 2) // groups)  # ceil: both parts fit their groups
        pts = centres[rows]
        axis = 0 if np.ptp(pts[:, 0]) >= np.ptp(pts[:, 1]) else 1
        ordered = rows[np.lexsort((rows, pts[:, 1 - axis], pts[:, axis]))]
        todo += [ordered[n_first:], ordered[:n_first]]  # the first part is split (and listed) first
    return tiles


def _rotate(q: tuple[float, ...], v: tuple[float, ...]) -> tuple[float, float, float]:
    """The vector v rotated by the unit quaternion q = (x, y, z, w)."""
    qx, qy, qz, qw = q
    vx, vy, vz = v
    tx, ty, tz = 2.0 * (qy * vz - qz * vy), 2.0 * (qz * vx - qx * vz), 2.0 * (qx * vy - qy * vx)
    return (vx + qw * tx + qy * tz - qz * ty, vy + qw * ty + qz * tx - qx * tz, vz + qw * tz + qx * ty - qy * tx)

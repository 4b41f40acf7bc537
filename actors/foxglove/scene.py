"""The 3D scene of a run as Foxglove messages: maze walls, gate, robot, sensor rays, pose.

Frames: ``maze`` (x east, y north, origin at the maze's south-west corner, as world.geometry)
and ``base_link`` (the robot: x forward, y left), linked by the FrameTransform built from the
simulator's Truth. The geometry helpers return plain numbers so they are testable; the
``*_update`` functions wrap them in foxglove messages.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from foxglove.messages import (
    Color,
    CubePrimitive,
    FrameTransform,
    LinePrimitive,
    LinePrimitiveLineType,
    Log,
    LogLevel,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    TextPrimitive,
    Timestamp,
    Vector3,
)

from world.robot_model import RobotModel
from bridge.messages import Frame, LogRecord, Truth
from world.geometry import World

MAZE_FRAME = "maze"
ROBOT_FRAME = "base_link"
WALL_HEIGHT_M = 0.20
"""As the PyBullet body builds its walls."""
RAY_HEIGHT_M = 0.05
WALL_COLOR = Color(r=0.55, g=0.55, b=0.6, a=1.0)
GATE_COLOR = Color(r=0.1, g=0.35, b=1.0, a=0.5)
ROBOT_COLOR = Color(r=1.0, g=0.55, b=0.0, a=1.0)
HIT_COLOR = Color(r=1.0, g=0.1, b=0.1, a=1.0)
OPEN_COLOR = Color(r=0.1, g=0.9, b=0.3, a=1.0)
TRAIL_COLOR = Color(r=1.0, g=0.55, b=0.0, a=0.8)
NODE_COLORS = {
    "root": Color(r=0.106, g=0.369, b=0.125, a=1.0), "E": Color(r=0.4, g=0.733, b=0.416, a=1.0),
    "O": Color(r=0.992, g=0.847, b=0.208, a=1.0), "D": Color(r=0.898, g=0.224, b=0.208, a=1.0),
    "F": Color(r=0.118, g=0.533, b=0.898, a=1.0),
}
"""Node fill by type, as tree.png draws them: root dark green, EXPLORED green, OBSERVED yellow,
DEAD_END red, FINAL blue."""
NODE_SIZE_M = 0.06
LABEL_HEIGHT_M = 0.12
LOG_LEVELS = ((50, LogLevel.Fatal), (40, LogLevel.Error), (30, LogLevel.Warning), (20, LogLevel.Info), (0, LogLevel.Debug))
"""Python logging level thresholds, highest first, and the Foxglove level each starts."""

Box3 = tuple[tuple[float, float, float], tuple[float, float, float]]
"""(centre xyz, size xyz) in metres."""


@dataclass(frozen=True, kw_only=True)
class Ray:
    """One sensor beam in the robot frame: from its mount to the reading, or full range if open."""

    name: str
    start_xy: tuple[float, float]
    end_xy: tuple[float, float]
    open: bool


def wall_cubes(world: World, *, height_m: float = WALL_HEIGHT_M) -> list[Box3]:
    """One box per wall run of the world, standing on the floor."""
    return [
        (((x0 + x1) / 2.0, (y0 + y1) / 2.0, height_m / 2.0), (x1 - x0, y1 - y0, height_m))
        for x0, y0, x1, y1 in world.wall_boxes.tolist()
    ]


def sensor_rays(frame: Frame, model: RobotModel) -> list[Ray]:
    """The three beams of a frame; a None reading (nothing in the window) is drawn open."""
    readings = {"front": frame.front_m, "left": frame.left_m, "right": frame.right_m}
    rays = []
    for mount in model.sensors:
        reading = readings[mount.name]
        length = model.sensor_max_m if reading is None else reading
        end = (mount.x_m + length * math.cos(mount.yaw_rad), mount.y_m + length * math.sin(mount.yaw_rad))
        rays.append(Ray(name=mount.name, start_xy=(mount.x_m, mount.y_m), end_xy=end, open=reading is None))
    return rays


def yaw_quaternion(yaw_deg: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by yaw_deg counter-clockwise about z (compass convention)."""
    half = math.radians(yaw_deg) / 2.0
    return 0.0, 0.0, math.sin(half), math.cos(half)


def _cube(box: Box3, color: Color) -> CubePrimitive:
    (cx, cy, cz), (sx, sy, sz) = box
    return CubePrimitive(
        pose=Pose(position=Vector3(x=cx, y=cy, z=cz), orientation=Quaternion(w=1.0)),
        size=Vector3(x=sx, y=sy, z=sz), color=color,
    )


def maze_update(world: World) -> SceneUpdate:
    """The walls and the exit gate (a flat translucent box), in the maze frame."""
    x0, y0, x1, y1 = world.gate_box.tolist()
    gate = (((x0 + x1) / 2.0, (y0 + y1) / 2.0, 0.005), (x1 - x0, y1 - y0, 0.01))
    return SceneUpdate(entities=[
        SceneEntity(frame_id=MAZE_FRAME, id="walls", cubes=[_cube(b, WALL_COLOR) for b in wall_cubes(world)]),
        SceneEntity(frame_id=MAZE_FRAME, id="gate", cubes=[_cube(gate, GATE_COLOR)]),
    ])


def robot_update(frame: Frame | None, model: RobotModel, *, stamp: Timestamp) -> SceneUpdate:
    """The robot's body and (once a frame arrived) its sensor rays, locked to the robot frame."""
    body = _cube(((0.0, 0.0, model.height_m / 2.0), (model.length_m, model.width_m, model.height_m)), ROBOT_COLOR)
    lines = [
        LinePrimitive(
            type=LinePrimitiveLineType.LineStrip, thickness=0.01,
            points=[Point3(x=r.start_xy[0], y=r.start_xy[1], z=RAY_HEIGHT_M), Point3(x=r.end_xy[0], y=r.end_xy[1], z=RAY_HEIGHT_M)],
            color=OPEN_COLOR if r.open else HIT_COLOR,
        )
        for r in (sensor_rays(frame, model) if frame is not None else [])
    ]
    return SceneUpdate(entities=[
        SceneEntity(timestamp=stamp, frame_id=ROBOT_FRAME, id="robot", frame_locked=True, cubes=[body], lines=lines),
    ])


def pose_transform(truth: Truth, *, stamp: Timestamp) -> FrameTransform:
    """The robot's ground-truth pose as the maze -> base_link transform."""
    qx, qy, qz, qw = yaw_quaternion(truth.yaw_deg)
    return FrameTransform(
        timestamp=stamp, parent_frame_id=MAZE_FRAME, child_frame_id=ROBOT_FRAME,
        translation=Vector3(x=truth.x_m, y=truth.y_m, z=0.0),
        rotation=Quaternion(x=qx, y=qy, z=qz, w=qw),
    )


@dataclass(frozen=True, kw_only=True)
class NodeMark:
    """A node of the tree where it was sensed, with its type (``root`` or a label's E/O/D/F)."""

    name: str
    xy: tuple[float, float]
    type: str


def trail_update(path_xy: list[tuple[float, float]], nodes: list[NodeMark], *, stamp: Timestamp) -> SceneUpdate:
    """The path driven so far as one line, and each sensed node as a coloured ball with its name."""
    trail = LinePrimitive(
        type=LinePrimitiveLineType.LineStrip, thickness=0.01, color=TRAIL_COLOR,
        points=[Point3(x=x, y=y, z=0.01) for x, y in path_xy],
    )
    balls = [
        SpherePrimitive(pose=Pose(position=Vector3(x=n.xy[0], y=n.xy[1], z=NODE_SIZE_M / 2.0), orientation=Quaternion(w=1.0)),
                        size=Vector3(x=NODE_SIZE_M, y=NODE_SIZE_M, z=NODE_SIZE_M),
                        color=NODE_COLORS.get(n.type, NODE_COLORS["O"]))
        for n in nodes
    ]
    labels = [
        TextPrimitive(pose=Pose(position=Vector3(x=n.xy[0], y=n.xy[1], z=LABEL_HEIGHT_M), orientation=Quaternion(w=1.0)),
                      billboard=True, font_size=12.0, scale_invariant=True, color=Color(r=1.0, g=1.0, b=1.0, a=1.0), text=n.name)
        for n in nodes
    ]
    entities = [SceneEntity(timestamp=stamp, frame_id=MAZE_FRAME, id="trail", lines=[trail] if len(path_xy) > 1 else [])]
    entities.append(SceneEntity(timestamp=stamp, frame_id=MAZE_FRAME, id="nodes", spheres=balls, texts=labels))
    return SceneUpdate(entities=entities)


def log_message(record: LogRecord, *, stamp: Timestamp) -> Log:
    """A component's log line as a foxglove.Log (name: the component), stamped by the caller."""
    level = next(fox for threshold, fox in LOG_LEVELS if record.level >= threshold)
    return Log(timestamp=stamp, level=level, message=record.message, name=record.component)

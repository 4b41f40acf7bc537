"""What Foxglove shows of a run, built from the run's messages: for the live server and mp-record.

``RunView`` takes the robot's messages as they come and answers the Foxglove channels' payloads,
every one stamped with robot time (the newest frame's or truth's ``t_s``), never wall time:

- ``/maze`` (walls and gate), ``/robot`` (body and sensor rays), ``/trail`` (the path driven and
  the tree's nodes where they were sensed, coloured by type): foxglove.SceneUpdate;
- ``/pose`` (the ground truth, maze -> base_link): foxglove.FrameTransform;
- ``/log`` (every component's log lines): foxglove.Log;
- ``/frame``, ``/wheels``, ``/decision``, ``/tree``: the messages themselves as JSON with their
  JSON schemas, so that a Plot panel takes e.g. ``/frame.front_m`` or ``/wheels.left_rad_s``.

Scenes are redrawn by ``due(now_s)``, paced on the caller's clock (wall time live, receive time
in a recording): a lockstep body runs far faster than a screen refreshes.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

from foxglove import Schema
from foxglove.messages import FrameTransform, Log, SceneUpdate, Timestamp

from actors.agent.poses import PoseLog
from actors.controller.tree import parse_edges
from actors.foxglove.scene import NodeMark, log_message, maze_update, pose_transform, robot_update, trail_update
from bridge import messages as m
from bridge.recording import json_schema
from world.geometry import World
from world.robot_model import FREENOVE_4WD, RobotModel

MAZE_PERIOD_S = 1.0
"""The maze is re-sent this often, so a client that connects late still gets it."""
VIEW_PERIOD_S = 0.05
TRAIL_PERIOD_S = 0.5
TRAIL_STEP_M = 0.02
"""A new point of the trail every this far driven."""


@dataclass(frozen=True, kw_only=True)
class ViewChannel:
    """One Foxglove channel: topic, schema and message encoding; ``derived`` when it is drawn
    from the messages rather than being one of them (a recording holds the messages already)."""

    topic: str
    schema: Schema
    message_encoding: str
    derived: bool


@dataclass(frozen=True, kw_only=True)
class Output:
    """One payload for one channel, with its robot time."""

    topic: str
    data: bytes
    t_ns: int


def _scene(topic: str, kind: type[SceneUpdate] | type[FrameTransform] | type[Log]) -> ViewChannel:
    return ViewChannel(topic=topic, schema=kind.get_schema(), message_encoding="protobuf", derived=True)


def _json(topic: str, msg_type: type[m.Message]) -> ViewChannel:
    schema = Schema(name=msg_type.__name__, encoding="jsonschema", data=json.dumps(json_schema(msg_type)).encode())
    return ViewChannel(topic=topic, schema=schema, message_encoding="json", derived=False)


CHANNELS = (
    _scene("/maze", SceneUpdate), _scene("/robot", SceneUpdate), _scene("/trail", SceneUpdate),
    _scene("/pose", FrameTransform), _scene("/log", Log),
    _json("/frame", m.Frame), _json("/wheels", m.WheelCommand), _json("/decision", m.Decision), _json("/tree", m.TreeSnapshot),
)


def stamp_of(t_s: float) -> Timestamp:
    """A robot time as a Foxglove timestamp (seconds since the run's start, from 1970)."""
    return Timestamp.from_epoch_secs(max(t_s, 0.0))


class RunView:
    """The state of a run as Foxglove draws it; ``take`` each message, ``due`` on a clock."""

    def __init__(self, *, world: World, model: RobotModel = FREENOVE_4WD) -> None:
        self.world = world
        self.model = model
        self.t_s = 0.0
        """The newest robot time heard."""
        self._maze = maze_update(world).encode()
        self._poses = PoseLog()
        self._frame: m.Frame | None = None
        self._truth: m.Truth | None = None
        self._node_types: dict[str, str] = {"root": "root"}
        self._trail: list[tuple[float, float]] = []
        self._robot_dirty = self._trail_dirty = False
        self._next = {"/maze": -math.inf, "/robot": -math.inf, "/trail": -math.inf}

    @property
    def _t_ns(self) -> int:
        return max(int(self.t_s * 1e9), 0)

    def take(self, msg: m.Message) -> list[Output]:
        """Note one message; the payloads it gives at once (logs and the JSON channels)."""
        if isinstance(msg, m.Frame):
            self.t_s = max(self.t_s, msg.t_s)
            self._frame, self._robot_dirty = msg, True
            return [Output(topic="/frame", data=m.encode(msg), t_ns=self._t_ns)]
        if isinstance(msg, m.TruthBatch):
            self._take_truths(msg.truths)
            return []
        if isinstance(msg, m.WheelCommand):
            return [Output(topic="/wheels", data=m.encode(msg), t_ns=self._t_ns)]
        if isinstance(msg, m.Decision):
            self.t_s = max(self.t_s, msg.t_s)
            known = set(self._poses.node_xy)
            self._poses.add_decision(msg)
            self._trail_dirty |= set(self._poses.node_xy) != known
            return [Output(topic="/decision", data=m.encode(msg), t_ns=self._t_ns)]
        if isinstance(msg, m.TreeSnapshot):
            self._take_tree(msg)
            return [Output(topic="/tree", data=m.encode(msg), t_ns=self._t_ns)]
        if isinstance(msg, m.LogRecord):
            stamp = stamp_of(self.t_s)
            return [Output(topic="/log", data=log_message(msg, stamp=stamp).encode(), t_ns=self._t_ns)]
        return []

    def _take_truths(self, truths: list[m.Truth]) -> None:
        if not truths:
            return
        known = len(self._poses.node_xy)
        self._poses.add_truths(truths)
        for truth in truths:
            last = self._trail[-1] if self._trail else None
            if last is None or math.hypot(truth.x_m - last[0], truth.y_m - last[1]) >= TRAIL_STEP_M:
                self._trail.append((truth.x_m, truth.y_m))
                self._trail_dirty = True
        self._trail_dirty |= len(self._poses.node_xy) != known
        self._truth = truths[-1]
        self.t_s = max(self.t_s, self._truth.t_s)
        self._robot_dirty = True

    def _take_tree(self, tree: m.TreeSnapshot) -> None:
        self.t_s = max(self.t_s, tree.t_s)
        try:
            edges = parse_edges(tree.tree_dict)
        except ValueError:
            return  # the controller sent a tree the agent will refuse; the view keeps the last good one
        types = {"root": "root"} | {child: edge.type.value for children in edges.values() for child, edge in children.items()}
        if types != self._node_types:
            self._node_types, self._trail_dirty = types, True

    def due(self, now_s: float) -> list[Output]:
        """The scenes whose time has come on the caller's clock: the maze every MAZE_PERIOD_S,
        the robot and its pose when they moved (at most every VIEW_PERIOD_S), the trail when it
        grew (at most every TRAIL_PERIOD_S)."""
        out: list[Output] = []
        stamp = stamp_of(self.t_s)
        if now_s >= self._next["/maze"]:
            out.append(Output(topic="/maze", data=self._maze, t_ns=self._t_ns))
            self._next["/maze"] = now_s + MAZE_PERIOD_S
        if self._robot_dirty and now_s >= self._next["/robot"]:
            if self._truth is not None:
                out.append(Output(topic="/pose", data=pose_transform(self._truth, stamp=stamp).encode(), t_ns=self._t_ns))
            out.append(Output(topic="/robot", data=robot_update(self._frame, self.model, stamp=stamp).encode(), t_ns=self._t_ns))
            self._robot_dirty, self._next["/robot"] = False, now_s + VIEW_PERIOD_S
        if self._trail_dirty and now_s >= self._next["/trail"]:
            nodes = [NodeMark(name=name, xy=xy, type=self._node_types.get(name, "O")) for name, xy in self._poses.node_xy.items()]
            out.append(Output(topic="/trail", data=trail_update(self._trail, nodes, stamp=stamp).encode(), t_ns=self._t_ns))
            self._trail_dirty, self._next["/trail"] = False, now_s + TRAIL_PERIOD_S
        return out

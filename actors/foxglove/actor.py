"""The Foxglove actor: a foxglove-sdk websocket server on loopback showing the robot's run live.

Channels: ``/maze`` (walls and gate, re-sent every ``MAZE_PERIOD_S`` so a client that connects
late still gets them), ``/robot`` (the body and its three sensor rays, from the latest Frame),
``/pose`` (the Truth pose as a FrameTransform), and ``/decision`` and ``/tree`` (the
controller's Decision and TreeSnapshot messages as JSON, with their msgspec JSON schemas).
The scene is redrawn at most every ``VIEW_PERIOD_S``: a lockstep body runs far faster than
a screen refreshes. It listens on 127.0.0.1 only; open the app on ws://127.0.0.1:<port>.
"""

from __future__ import annotations

import asyncio
import time
from typing import Any

import foxglove
from foxglove.channels import FrameTransformChannel, SceneUpdateChannel
from foxglove.messages import Timestamp
from foxglove.websocket import WebSocketServer

from world.robot_model import FREENOVE_4WD, RobotModel
from actors.foxglove.scene import maze_update, pose_transform, robot_update
from bridge.actor import Actor
from bridge.keys import Topics
from bridge import messages as m
from bridge.recording import json_schema
from world.geometry import World

HOST = "127.0.0.1"
DEFAULT_PORT = 8765
"""The Foxglove app's default websocket port."""
MAZE_PERIOD_S = 1.0
VIEW_PERIOD_S = 0.05


class FoxgloveActor(Actor):
    """Bridges the robot's frame, truth, decision and tree topics to a Foxglove websocket server."""

    name = "foxglove"
    observer = True
    needs_logger = False
    """A viewer also watches runs without a logger (e.g. a replay): start serving at once."""

    def __init__(self, *, world: World, port: int = DEFAULT_PORT, model: RobotModel = FREENOVE_4WD,
                 **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.world = world
        self.model = model
        self.port = port
        """The websocket port (0: any free port; the bound port once serving)."""
        self._server: WebSocketServer | None = None
        self._frame: m.Frame | None = None
        self._truth: m.Truth | None = None
        self._dirty = False

    def info(self) -> dict[str, Any]:
        serving = self._server is not None
        return {**super().info(), "url": f"ws://{HOST}:{self.port}" if serving else None}

    async def main(self) -> int:
        context = foxglove.Context()
        try:
            server = foxglove.start_server(
                name=f"MetalPhoenix {self.keys.root}", host=HOST, port=self.port, context=context)
        except RuntimeError as exc:
            raise RuntimeError(f"cannot serve Foxglove on {HOST}:{self.port}: {exc}") from None
        self.port = server.port
        self._server = server
        self._maze = SceneUpdateChannel("/maze", context=context)
        self._robot = SceneUpdateChannel("/robot", context=context)
        self._pose = FrameTransformChannel("/pose", context=context)
        self._decisions = foxglove.Channel("/decision", schema=json_schema(m.Decision), context=context)
        self._trees = foxglove.Channel("/tree", schema=json_schema(m.TreeSnapshot), context=context)
        self.subscribe_topic(Topics.FRAME, self._on_frame)
        self.subscribe_topic(Topics.TRUTH, self._on_truth)
        self.subscribe_topic(Topics.DECISION, lambda msg: self._decisions.log(m.encode(msg)))
        self.subscribe_topic(Topics.TREE, lambda msg: self._trees.log(m.encode(msg)))
        self.log.info("Foxglove live view of %s on ws://%s:%d", self.keys.root, HOST, self.port)
        maze = maze_update(self.world)
        next_maze = time.monotonic()
        while not self.stop_requested.is_set():
            if time.monotonic() >= next_maze:
                self._maze.log(maze)
                next_maze += MAZE_PERIOD_S
            if self._dirty:
                self._draw_robot()
            try:
                await asyncio.wait_for(self.stop_requested.wait(), VIEW_PERIOD_S)
            except asyncio.TimeoutError:
                pass
        return 0

    def _on_frame(self, frame: m.Frame) -> None:
        self._frame = frame
        self._dirty = True

    def _on_truth(self, batch: m.TruthBatch) -> None:
        self._truth = batch.truths[-1] if batch.truths else self._truth
        self._dirty = True

    def _draw_robot(self) -> None:
        stamp = Timestamp.from_epoch_secs(time.time())
        if self._truth is not None:
            self._pose.log(pose_transform(self._truth, stamp=stamp))
        self._robot.log(robot_update(self._frame, self.model, stamp=stamp))
        self._dirty = False

    async def on_stop(self) -> None:
        if self._server is not None:
            self._server.stop()
            self._server = None

"""The Foxglove actor: a foxglove-sdk websocket server on loopback showing the robot's run live.

The channels are ``actors.foxglove.view``'s: the maze, the robot and its rays, the trail of the
path with the tree's nodes, the pose, every component's logs, and the frame, wheel, decision and
tree messages as plottable JSON, all stamped with robot time. foxglove-sdk serves on a private
loopback port; clients connect to the public one through ``SubprotocolProxy``, which speaks both
``foxglove.sdk.v1`` and ``foxglove.websocket.v1``. Without --port the public port is 8765, the
Foxglove app's default, or any free port when 8765 is taken (a second run beside a first): the
URL is printed on stderr and served in the actor's info.
"""

from __future__ import annotations

import asyncio
import sys
import time
from typing import Any

import foxglove
from foxglove.websocket import WebSocketServer

from actors.foxglove.subprotocols import SubprotocolProxy
from actors.foxglove.view import CHANNELS, Output, RunView
from bridge.actor import Actor
from bridge.keys import Topics
from bridge import messages as m
from world.geometry import World
from world.robot_model import FREENOVE_4WD, RobotModel

HOST = "127.0.0.1"
DEFAULT_PORT = 8765
"""The Foxglove app's default websocket port."""
TICK_S = 0.05


class FoxgloveActor(Actor):
    """Bridges the robot's topics and logs to a Foxglove websocket server."""

    name = "foxglove"
    observer = True
    needs_logger = False
    """A viewer also watches runs without a logger (e.g. a replay): start serving at once."""

    def __init__(self, *, world: World, port: int | None = None, model: RobotModel = FREENOVE_4WD,
                 **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.view = RunView(world=world, model=model)
        self.port = port
        """The public websocket port asked for (None: 8765, else any free one; 0: any free one);
        the bound port once serving."""
        self._server: WebSocketServer | None = None
        self._proxy: SubprotocolProxy | None = None
        self._channels: dict[str, foxglove.Channel] = {}

    def info(self) -> dict[str, Any]:
        serving = self._proxy is not None
        return {**super().info(), "url": f"ws://{HOST}:{self.port}" if serving else None}

    async def main(self) -> int:
        context = foxglove.Context()
        try:
            server = foxglove.start_server(name=f"MetalPhoenix {self.keys.root}", host=HOST, port=0, context=context)
        except RuntimeError as exc:
            raise RuntimeError(f"cannot serve Foxglove on {HOST}: {exc}") from None
        self._server = server
        proxy = SubprotocolProxy(host=HOST, upstream_port=server.port)
        try:
            taken = await proxy.start(port=self.port, default_port=DEFAULT_PORT)
        except OSError as exc:
            raise RuntimeError(f"cannot serve Foxglove on {HOST}:{self.port}: {exc.strerror}") from None
        self._proxy, self.port = proxy, proxy.port
        self._channels = {
            c.topic: foxglove.Channel(c.topic, schema=c.schema, message_encoding=c.message_encoding, context=context)
            for c in CHANNELS
        }
        self.subscribe_topic(Topics.FRAME, self._take)
        self.subscribe_topic(Topics.TRUTH, self._take)
        self.subscribe_topic(Topics.WHEELS, self._take)
        self.subscribe_topic(Topics.DECISION, self._take)
        self.subscribe_topic(Topics.TREE, self._take)
        self.subscribe(self.keys.logs, m.LogRecord, self._take)
        note = f" ({DEFAULT_PORT} is taken)" if taken else ""
        print(f"foxglove: live view of {self.keys.root} on ws://{HOST}:{self.port}{note}", file=sys.stderr, flush=True)
        self.log.info("Foxglove live view of %s on ws://%s:%d", self.keys.root, HOST, self.port)
        while not self.stop_requested.is_set():
            self._send(self.view.due(time.monotonic()))
            try:
                await asyncio.wait_for(self.stop_requested.wait(), TICK_S)
            except asyncio.TimeoutError:
                pass
        return 0

    def _take(self, msg: m.Message) -> None:
        self._send(self.view.take(msg))

    def _send(self, outputs: list[Output]) -> None:
        for out in outputs:
            self._channels[out.topic].log(out.data, log_time=out.t_ns)

    async def on_stop(self) -> None:
        if self._proxy is not None:
            await self._proxy.stop()
            self._proxy = None
        if self._server is not None:
            self._server.stop()
            self._server = None

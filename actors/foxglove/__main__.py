"""``python -m actors.foxglove --maze FILE``: serve a robot's run to the Foxglove app.

Open Foxglove, "Open connection", Foxglove WebSocket, ws://127.0.0.1:8765, and pick the
``maze`` display frame in the 3D panel. Only loopback is served; to watch a run on another
machine, forward the port (ssh -L 8765:127.0.0.1:8765 host).
"""

from __future__ import annotations

import sys

from bridge.actor import run_actor
from bridge import prologue
from bridge.cli import actor_options, add_actor_args
from bridge.session import DEFAULT_HUB
from actors.foxglove.actor import DEFAULT_PORT, FoxgloveActor
from world.cli import add_world_args, world_from_args


def main(argv: list[str] | None = None) -> int:
    parser = prologue.parser("python -m actors.foxglove", __doc__)
    add_world_args(parser, maze_help="maze file of the run (default %(default)s)")
    parser.add_argument("--port", type=int, default=DEFAULT_PORT, help="websocket port on 127.0.0.1 (default %(default)s; 0: any free port)")
    add_actor_args(parser, default_connect=(DEFAULT_HUB,), attach=True, role="foxglove")
    args = parser.parse_args(argv)
    try:
        world = world_from_args(args)
    except (ValueError, OSError) as exc:
        return prologue.refuse(exc, prog="foxglove")
    return run_actor(FoxgloveActor(world=world, port=args.port, **actor_options(args)))


if __name__ == "__main__":
    sys.exit(main())

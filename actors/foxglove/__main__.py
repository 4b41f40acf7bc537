"""``python -m actors.foxglove --maze FILE``: serve a robot's run to the Foxglove app.

Open Foxglove (or Lichtblick), "Open connection", Foxglove WebSocket, the URL printed on stderr
(ws://127.0.0.1:8765 unless that port was taken), and pick the ``maze`` display frame in the 3D
panel. Only loopback is served; to watch a run on another
machine, forward the port (ssh -L 8765:127.0.0.1:8765 host). ``--maze`` also takes a recording
of mp-record (``run.mcap``): the maze it holds, to watch its replay (``mp-replay run.mcap``).
"""

from __future__ import annotations

import sys

from bridge.actor import run_actor
from bridge import prologue
from bridge.cli import actor_options, add_actor_args
from bridge.recording import read_maze
from bridge.session import DEFAULT_HUB
from actors.foxglove.actor import DEFAULT_PORT, FoxgloveActor
from world.cli import add_world_args, world_from_args


def main(argv: list[str] | None = None) -> int:
    parser = prologue.parser("python -m actors.foxglove", __doc__)
    add_world_args(parser, maze_help="maze file of the run, or a recording that holds it (default %(default)s)")
    parser.add_argument("--port", type=int, default=None,
                        help=f"websocket port on 127.0.0.1 (default {DEFAULT_PORT}, or any free port when it is taken; 0: any free port)")
    add_actor_args(parser, default_connect=(DEFAULT_HUB,), attach=True, role="foxglove")
    args = parser.parse_args(argv)
    try:
        if args.maze.suffix == ".mcap":
            recorded = read_maze(args.maze)
            if recorded is None:
                return prologue.refuse(f"{args.maze}: the recording holds no maze (record with mp-record --maze)", prog="foxglove")
            world = recorded.world()
        else:
            world = world_from_args(args)
    except (ValueError, OSError) as exc:
        return prologue.refuse(exc, prog="foxglove")
    return run_actor(FoxgloveActor(world=world, port=args.port, **actor_options(args)))


if __name__ == "__main__":
    sys.exit(main())

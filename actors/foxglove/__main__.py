"""``python -m actors.foxglove --maze FILE``: serve a robot's run to the Foxglove app.

Open Foxglove, "Open connection", Foxglove WebSocket, ws://127.0.0.1:8765, and pick the
``maze`` display frame in the 3D panel. Only loopback is served; to watch a run on another
machine, forward the port (ssh -L 8765:127.0.0.1:8765 host).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from bridge.actor import run_actor
from bridge.cli import add_actor_args, endpoints_from_args, keys_from_args
from bridge.session import DEFAULT_HUB
from world.dimensions import add_dimension_args
from actors.foxglove.actor import DEFAULT_PORT, FoxgloveActor


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m actors.foxglove", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--maze", type=Path, default=Path("mazes/maze_1.txt"), help="maze file of the run (default %(default)s)")
    add_dimension_args(parser)
    parser.add_argument("--port", type=int, default=DEFAULT_PORT, help="websocket port on 127.0.0.1 (default %(default)s; 0: any free port)")
    add_actor_args(parser, default_connect=(DEFAULT_HUB,), attach=True, role="foxglove")
    args = parser.parse_args(argv)
    try:
        from world.geometry import build_world
        from world.maze_file import load_maze

        world = build_world(load_maze(args.maze, allow_loops=True), corridor_m=args.corridor_m, wall_m=args.wall_m)
    except (ValueError, OSError) as exc:
        print(f"foxglove: {exc}", file=sys.stderr)
        return 2
    actor = FoxgloveActor(world=world, port=args.port, keys=keys_from_args(args),
                          endpoints=endpoints_from_args(args), severity=args.severity)
    return run_actor(actor)


if __name__ == "__main__":
    sys.exit(main())

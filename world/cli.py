"""``mp-maze``: generate a maze file, or show one with its start, exit, shortest path and loops.

    mp-maze generate --size 8x8 --seed 3 --out mazes/gen_8x8_s3.txt
    mp-maze generate --size 16x16 --seed 3 --loops 20 --out mazes/loops_16x16_k20_s3.txt
    mp-maze show mazes/maze_1.txt

A broken file prints its one-line error (file:line:column: what) on stderr and exits with status 2.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from bridge.prologue import refuse
from world.dimensions import add_dimension_args
from world.enums import Compass
from world.geometry import World, build_world
from world.maze_file import Maze, MazeError, format_maze, load_maze


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    parser = argparse.ArgumentParser(prog="mp-maze", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    gen = sub.add_parser("generate", help="write a seeded perfect maze")
    gen.add_argument("--size", type=_size, required=True, help="WxH, e.g. 8x8")
    gen.add_argument("--seed", type=int, required=True)
    gen.add_argument("--loops", type=int, default=None, metavar="K",
                     help="a maze with K loops, start in the south-west corner, 2x2 goal in the centre")
    gen.add_argument("--out", type=Path, help="file to write (default: print it)")
    show = sub.add_parser("show", help="print any valid maze (loops too) with its start, exit, shortest path and loops")
    show.add_argument("file", type=Path)
    args = parser.parse_args(argv)
    try:
        if args.command == "generate":
            from world.generator import generate_maze  # networkx: only the generators need it
            from world.loops import generate_loop_maze

            width, height = args.size
            if args.loops is None:
                maze = generate_maze(width=width, height=height, seed=args.seed)
            else:
                maze = generate_loop_maze(width=width, height=height, loops=args.loops, seed=args.seed)
            text = format_maze(maze)
            if args.out is None:
                sys.stdout.write(text)
            else:
                args.out.write_text(text, encoding="utf-8")
        else:
            print(describe(load_maze(args.file, allow_loops=True)))
    except (MazeError, ValueError, OSError) as exc:
        return refuse(exc, prog=None)  # the error names its file:line:column
    return 0


def add_world_args(parser: argparse.ArgumentParser, *, maze_help: str) -> None:
    """--maze, --corridor-m, --wall-m: the world an actor started alone runs in."""
    parser.add_argument("--maze", type=Path, default=Path("mazes/maze_1.txt"), help=maze_help)
    add_dimension_args(parser)


def world_from_args(args: argparse.Namespace) -> World:
    """The world of the options of ``add_world_args`` (a maze with loops is welcome).
    MazeError/ValueError, OSError: a bad maze file or size, in one line."""
    return build_world(load_maze(args.maze, allow_loops=True), corridor_m=args.corridor_m, wall_m=args.wall_m)


def describe(maze: Maze) -> str:
    """The maze drawn with '.' on the shortest path and 'E' in the exit cell, then its numbers."""
    world = build_world(maze)
    path = world.shortest_path_cells()
    lines = [list(line) for line in format_maze(maze).splitlines()]
    for cell in path[1:]:
        c, r = cell
        row = lines[2 * (maze.height - 1 - r) + 1]
        if row[4 * c + 2] == " ":
            row[4 * c + 2] = "E" if cell in maze.exit_cells else "."
    adjacent = maze.neighbours()
    dead_ends = sum(1 for passages in adjacent.values() if len(passages) == 1)
    components, unseen = 0, set(adjacent)
    while unseen:
        components += 1
        unseen -= maze.reachable(next(iter(unseen)))
    loops = len(maze.passages()) - len(adjacent) + components
    if maze.exit:
        exit_text = f"{maze.exit[0]} side {maze.exit[1]}"
    else:
        exit_text = f"G cells {sorted(maze.goal_cells)}"
    return "\n".join(
        ["".join(row) for row in lines]
        + [
            f"size: {maze.width}x{maze.height}",
            f"start: {maze.start} facing {Compass(maze.start_heading_deg).name}",
            f"exit: {exit_text}",
            f"dead ends: {dead_ends}",
            f"loops: {loops}" + (" (a perfect maze)" if loops == 0 else " (independent cycles of the cell graph)"),
            f"shortest path: {len(path)} cells, {world.shortest_path_m():.2f} m",
        ]
    )


def _size(text: str) -> tuple[int, int]:
    """Parse 'WxH'."""
    try:
        w, h = (int(part) for part in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size {text!r} is not WxH, e.g. 8x8") from None
    return w, h


if __name__ == "__main__":
    sys.exit(main())

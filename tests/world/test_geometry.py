"""The metric world: merged wall boxes, solid posts, gate, start pose, cells and shortest path."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from world.generator import generate_maze
from world.geometry import build_world
from world.maze_file import load_maze, parse_maze
from world.raycast import cast_rays

MAZE_1 = Path(__file__).resolve().parents[2] / "mazes" / "maze_1.txt"
PITCH = 0.57


def _inside(boxes: np.ndarray, x: float, y: float) -> bool:
    return bool(((boxes[:, 0] <= x) & (x <= boxes[:, 2]) & (boxes[:, 1] <= y) & (y <= boxes[:, 3])).any())


def test_boxes_are_merged_and_match_the_map_exactly() -> None:
    maze = generate_maze(width=32, height=32, seed=1)
    world = build_world(maze)
    unit_walls = int(maze.h_walls.sum() + maze.v_walls.sum())
    assert len(world.wall_boxes) < 0.6 * unit_walls  # 538 boxes for 1088 unit walls
    boxes, wall = world.wall_boxes, world.wall_m
    for j in range(maze.height + 1):
        for c in range(maze.width):  # the middle of each horizontal wall position
            assert _inside(boxes, c * PITCH + wall + 0.235, j * PITCH + wall / 2) == maze.h_walls[j, c]
    for r in range(maze.height):
        for i in range(maze.width + 1):
            assert _inside(boxes, i * PITCH + wall / 2, r * PITCH + wall + 0.235) == maze.v_walls[r, i]
    for i in range(maze.width + 1):  # every post is solid
        for j in range(maze.height + 1):
            assert _inside(boxes, i * PITCH + wall / 2, j * PITCH + wall / 2)
    for cell in maze.cells():  # and every cell's free square is free
        assert not _inside(boxes, *world.cell_center(cell))


def test_isolated_posts_are_boxes() -> None:
    open_2x2 = parse_maze("o---o---o\n| S     |\no   o   o\n|       |\no---o   o\n", allow_loops=True)
    world = build_world(open_2x2)
    assert [PITCH, PITCH, PITCH + 0.1, PITCH + 0.1] in world.wall_boxes.tolist()


def test_maze_1_start_gate_and_shortest_path() -> None:
    world = build_world(load_maze(MAZE_1))
    x, y, yaw = world.start_pose
    assert (x, y) == pytest.approx((7 * PITCH + 0.335, 0.335), abs=1e-12)
    assert yaw == math.pi / 2
    assert world.gate_box.tolist() == pytest.approx([0.1, 8 * PITCH, PITCH, 8 * PITCH + 0.1])
    path = world.shortest_path_cells()
    assert path[0] == (7, 0) and path[-1] == (0, 7) and len(path) == 39
    assert world.shortest_path_m() == pytest.approx(38 * PITCH + PITCH / 2)


def test_goal_cells_gate_is_their_bounding_box() -> None:
    maze = parse_maze("o---o---o---o\n|     G   G |\no   o   o   o\n| S |       |\no---o---o---o\n", allow_loops=True)
    world = build_world(maze)
    assert world.gate_box.tolist() == pytest.approx([PITCH + 0.1, PITCH + 0.1, 3 * PITCH, 2 * PITCH])
    assert world.shortest_path_cells() == [(0, 0), (0, 1), (1, 1)]
    assert world.shortest_path_m() == pytest.approx(2 * PITCH)


def test_cell_center_and_cell_at_are_inverse() -> None:
    world = build_world(generate_maze(width=9, height=5, seed=3))
    for cell in world.maze.cells():
        x, y = world.cell_center(cell)
        assert world.cell_at(x, y) == cell
        assert world.cell_at(x + 0.28, y - 0.28) == cell
    assert world.cell_at(-0.5, 1.0) is None and world.cell_at(1.0, 5 * PITCH + 0.2) is None


def test_ray_north_from_maze_1_start_hits_the_mapped_wall() -> None:
    world = build_world(load_maze(MAZE_1))
    maze = world.maze
    x, y, _ = world.start_pose
    cell = maze.start
    while maze.is_open(cell, "N"):
        cell = (cell[0], cell[1] + 1)
    wall_y = (cell[1] + 1) * world.pitch_m  # south face of the wall north of that cell
    assert cell == (7, 1)
    d = cast_rays(world.wall_boxes, [[x, y]], [math.pi / 2], 10.0)[0]
    assert d == pytest.approx(wall_y - y, abs=1e-12)
    assert d == pytest.approx(0.805)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [({"corridor_m": 0.44}, "corridor_m=0.44 is outside"), ({"corridor_m": 0.51}, "corridor_m=0.51"),
     ({"wall_m": 0.09}, "wall_m=0.09 is below")],
)
def test_dimensions_outside_the_report_are_refused(kwargs: dict[str, float], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        build_world(load_maze(MAZE_1), **kwargs)

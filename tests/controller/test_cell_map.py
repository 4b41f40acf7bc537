"""The cell map: one state per side shared by both cells, export round trip, rendering, and the
check against a real maze."""

from __future__ import annotations

import json

import pytest

from actors.controller.cellmap import SIDES, CellMap, Side, neighbour, side_toward
from world.enums import Compass
from world.loops import generate_loop_maze
from world.maze_file import format_maze

N, E, S, W = Compass.NORTH, Compass.EAST, Compass.SOUTH, Compass.WEST


def _sensed(maze, cells) -> CellMap:
    """A map that sensed every side of cells exactly as the maze has them."""
    cmap = CellMap()
    for cell in cells:
        for side in SIDES:
            cmap.set(cell, side, Side.OPEN if maze.is_open(cell, side.letter) else Side.WALL)
        cmap.visit(cell)
    return cmap


def test_a_side_is_one_state_read_from_both_cells() -> None:
    cmap = CellMap()
    assert cmap.get((2, 3), N) is Side.UNKNOWN and not cmap.known((2, 3))
    assert cmap.set((2, 3), N, Side.WALL) and cmap.version == 1
    assert cmap.get((2, 4), S) is Side.WALL
    assert not cmap.set((2, 4), S, Side.WALL) and cmap.version == 1  # no change, no new version
    assert cmap.set((3, 3), W, Side.OPEN) and cmap.is_open((2, 3), E)
    assert (cmap.version, cmap.walls_version) == (2, 1)  # an opening leaves the walls as they were
    for side in (S, W):
        cmap.set((2, 3), side, Side.WALL)
    assert cmap.known((2, 3)) and cmap.open_sides((2, 3)) == [E]
    assert neighbour((2, 3), W) == (1, 3) and side_toward((2, 3), (2, 2)) is S
    with pytest.raises(ValueError, match=r"cells \(0, 0\) and \(2, 0\) are not neighbours"):
        side_toward((0, 0), (2, 0))


def test_export_is_plain_json_and_round_trips() -> None:
    maze = generate_loop_maze(width=6, height=6, loops=4, seed=1)
    cmap = _sensed(maze, [(0, 0), (0, 1), (1, 1), (4, 5)])
    data = cmap.to_dict()
    assert json.loads(json.dumps(data)) == data
    assert data["visited"] == [[0, 0], [0, 1], [1, 1], [4, 5]]
    assert [0, 0, "N"] in data["openings"] and [0, 0, "E"] in data["walls"]
    assert all(side in ("N", "E") for *_, side in data["walls"] + data["openings"])  # each side once
    again = CellMap.from_dict(data)
    assert again.to_dict() == data and again.mismatches(maze) == []


@pytest.mark.parametrize("bad", [{}, {"visited": [], "walls": [[0, 0, "X"]], "openings": []},
                                 {"visited": [["a", 0]], "walls": [], "openings": []}, [1, 2]])
def test_a_bad_export_is_refused_in_one_line(bad) -> None:
    with pytest.raises(ValueError, match="cell map: not a CellMap.to_dict") as info:
        CellMap.from_dict(bad)
    assert "\n" not in str(info.value)


def test_fully_sensed_map_renders_as_the_maze_file() -> None:
    maze = generate_loop_maze(width=5, height=4, loops=3, seed=2)
    cmap = _sensed(maze, maze.cells())
    marks = {maze.start: "S", **{cell: "G" for cell in maze.goal_cells}}
    assert cmap.render(marks=marks) == format_maze(maze)


def test_unknown_sides_render_as_dots() -> None:
    cmap = CellMap()
    cmap.set((0, 0), N, Side.OPEN)
    cmap.set((0, 0), E, Side.WALL)
    cmap.visit((0, 0))
    cmap.set((1, 0), N, Side.WALL)  # seen from afar: (1, 0) is in the extent, not visited
    assert cmap.extent() == (2, 1)
    assert cmap.render(marks={(0, 0): "S"}).splitlines() == [
        "o   o---o",
        ": S |   :",
        "o . o . o",
    ]
    assert cmap.render(size=(3, 2)).splitlines()[0] == "o . o . o . o"  # the maze's size when known


def test_mismatches_name_every_side_that_is_wrong_or_unknown_on_a_visited_cell() -> None:
    maze = generate_loop_maze(width=4, height=4, loops=2, seed=3)
    cmap = _sensed(maze, [(0, 0), (0, 1)])
    assert cmap.mismatches(maze) == []
    cmap.set((0, 0), N, Side.WALL)  # the start's only opening, sensed wrong
    cmap.visit((3, 3))              # visited, never sensed
    cmap.visit((4, 0))              # outside the maze
    problems = cmap.mismatches(maze)
    assert "cell (0, 0) NORTH: map wall, maze open" in problems
    assert "cell (0, 1) SOUTH: map wall, maze open" in problems
    assert sum(p.startswith("cell (3, 3)") and "map unknown" in p for p in problems) == 4
    assert "cell (4, 0) is outside the 4x4 maze" in problems

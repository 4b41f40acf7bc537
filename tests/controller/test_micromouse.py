"""The micromouse strategy on the cell level: its speed run is a shortest path, proven before it."""

from __future__ import annotations

import statistics

from actors.controller.cellmap import CellMap, Side
from actors.controller.strategies.floodfill import Floodfill
from actors.controller.strategies.micromouse import Micromouse, known_flood
from tests.controller.test_cell_strategies import NESW, _mazes, walk
from world.enums import Compass
from world.geometry import build_world
from world.loops import contest_mazes


def test_the_speed_run_is_a_shortest_path_on_200_loop_mazes_where_flood_fill_misses_some() -> None:
    missed = 0
    for maze in _mazes(200):
        mm = Micromouse(priority=NESW, start=maze.start, goals=maze.goal_cells)
        run = walk(mm, maze)
        assert run.failure is None and run.cells[-1] in maze.goal_cells, maze.name
        phases = [m for i, m in enumerate(run.modes) if i == 0 or run.modes[i - 1] != m]
        assert phases[-2:] == ["RETURNING", "SPEED_RUN"] and phases[0] == "EXPLORING", maze.name
        true_cells = len(build_world(maze).shortest_path_cells())
        assert len(mm.path) == true_cells == len(run.cells) - run.modes.index("SPEED_RUN"), maze.name
        ff = Floodfill(priority=NESW, start=maze.start, goals=maze.goal_cells)
        walk(ff, maze)
        missed += len(ff.path) > true_cells
    assert missed > 0  # flood fill's speed run is longer on some; micromouse's never


def test_the_search_stays_within_4_shortest_paths_at_the_median_on_the_contest_mazes() -> None:
    ratios = []
    for maze in contest_mazes():
        mm = Micromouse(priority=NESW, start=maze.start, goals=maze.goal_cells)
        run = walk(mm, maze)
        search_steps = run.modes.index("SPEED_RUN")
        ratios.append(search_steps / (len(build_world(maze).shortest_path_cells()) - 1))
    assert statistics.median(ratios) <= 4.0, statistics.median(ratios)


def test_a_route_is_proven_only_when_no_unknown_side_could_shorten_it() -> None:
    # a 3x1 corridor known open from the start (0, 0) to the goal (2, 0): 2 steps
    cmap = CellMap()
    mm = Micromouse(priority=NESW, start=(0, 0), goals=frozenset({(2, 0)}))
    for cell in ((0, 0), (1, 0), (2, 0)):
        cmap.visit(cell)
    cmap.set((0, 0), Compass.EAST, Side.OPEN)
    cmap.set((1, 0), Compass.EAST, Side.OPEN)
    assert known_flood(cmap, (0, 0))[(2, 0)] == 2
    assert mm._is_proven(cmap)  # nothing can be shorter than a straight corridor
    # a goal 2 steps away by a known detour of 4 while the direct side is unknown: not proven
    cmap = CellMap()
    mm = Micromouse(priority=NESW, start=(0, 0), goals=frozenset({(0, 2)}))
    for cell, side in (((0, 0), Compass.EAST), ((1, 0), Compass.NORTH), ((1, 1), Compass.NORTH),
                       ((1, 2), Compass.WEST)):
        cmap.set(cell, side, Side.OPEN)
        cmap.visit(cell)
    cmap.set((0, 1), Compass.SOUTH, Side.UNKNOWN)
    assert known_flood(cmap, (0, 0))[(0, 2)] == 4
    assert not mm._is_proven(cmap)
    cmap.set((0, 0), Compass.NORTH, Side.WALL)
    cmap.set((0, 1), Compass.EAST, Side.WALL)
    cmap.set((0, 1), Compass.NORTH, Side.WALL)
    assert mm._is_proven(cmap)  # the cell between them is walled off from both: the detour is shortest

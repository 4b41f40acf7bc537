"""Trémaux, flood fill and the visit tree at the cell level: no motion, each reached cell's sides
fed to the map as the maze has them, the robot stepping from cell to cell as the strategy says.
Hundreds of mazes run in a second, so the strategies' guarantees are checked on many."""

from __future__ import annotations

import dataclasses
from collections import Counter
from dataclasses import dataclass, field

import msgspec
import pytest

from actors.controller.cellmap import SIDES, CellMap, Side, neighbour
from actors.controller.enums import ControllerFailure
from world.enums import Compass
from actors.controller.strategies import make_strategy
from actors.controller.strategies.cell import by_priority
from actors.controller.strategies.floodfill import Floodfill, flood, shortest_known_path
from actors.controller.strategies.tremaux import Tremaux
from actors.controller.strategies.visit_tree import VisitTree
from bridge.messages import ControllerConfig
from world.geometry import build_world
from world.loops import generate_loop_maze
from world.maze_file import Cell, Maze, parse_maze

N, E, S, W = Compass.NORTH, Compass.EAST, Compass.SOUTH, Compass.WEST
NESW = [N, E, S, W]


@dataclass(kw_only=True)
class Walk:
    """A cell-level run: the cells stepped through, how often each passage was walked, the tree."""

    cells: list[Cell]
    passages: Counter = field(default_factory=Counter)
    cmap: CellMap = field(default_factory=CellMap)
    tree: VisitTree | None = None
    failure: str | None = None
    modes: list[str] = field(default_factory=list)


def walk(strategy, maze: Maze, *, max_steps: int = 20_000) -> Walk:
    """Step strategy through maze until it is in a goal cell with the gate counting (or out of
    an exit gap), or it fails."""
    cell, heading, came = maze.start, Compass(maze.start_heading_deg), None
    out = Walk(cells=[cell])
    out.tree = VisitTree(start=cell, cmap=out.cmap)
    for _ in range(max_steps):
        for side in SIDES:
            out.cmap.set(cell, side, Side.OPEN if maze.is_open(cell, side.letter) else Side.WALL)
        out.cmap.visit(cell)
        if strategy.final and cell in maze.goal_cells:
            return out
        out.tree.arrive(cell, heading)
        try:
            side = strategy.decide(cell, came, out.cmap, heading)
        except ControllerFailure as exc:
            out.failure = str(exc)
            return out
        out.tree.leave(cell, side)
        out.modes.append(strategy.mode)
        assert out.cmap.is_open(cell, side), f"{maze.name}: {strategy} left {cell} through a wall {side.name}"
        nxt = neighbour(cell, side)
        out.passages[frozenset((cell, nxt))] += 1
        if not (0 <= nxt[0] < maze.width and 0 <= nxt[1] < maze.height):
            out.cells.append(nxt)
            return out
        cell, heading, came = nxt, side, side.opposite
        out.cells.append(cell)
    raise AssertionError(f"{maze.name}: no end in {max_steps} steps")


def _mazes(count: int) -> list[Maze]:
    sizes = [(16, 16), (8, 8), (5, 9), (12, 7), (3, 3)]
    return [generate_loop_maze(width=w, height=h, loops=min(k % 30, w * h // 4), seed=k)
            for k in range(count) for w, h in [sizes[k % len(sizes)]]]


# --- Trémaux -------------------------------------------------------------------------------


def test_tremaux_reaches_the_goal_of_200_loop_mazes_walking_no_passage_more_than_twice() -> None:
    for maze in _mazes(200):
        run = walk(Tremaux(priority=NESW), maze)
        assert run.failure is None and run.cells[-1] in maze.goal_cells, maze.name
        assert max(run.passages.values()) <= 2, maze.name


def _walled_off_goal() -> Maze:
    """A 4x3 maze with a loop whose goal cell (3, 2) has walls all round (the loader would refuse it)."""
    return Maze(width=4, height=3, start=(0, 0), start_heading_deg=90.0, goal_cells=frozenset({(3, 2)}),
                h_walls=[[1, 1, 1, 1], [0, 0, 1, 0], [0, 1, 1, 1], [1, 1, 1, 1]],
                v_walls=[[1, 1, 0, 0, 1], [1, 0, 0, 0, 1], [1, 0, 0, 1, 1]])


def test_tremaux_with_no_reachable_exit_walks_every_passage_twice_and_ends_at_the_start() -> None:
    maze = _walled_off_goal()
    run = walk(Tremaux(priority=NESW), maze)
    assert run.failure == "maze fully explored, no exit"
    assert run.cells[-1] == maze.start
    graph = maze.graph()
    reachable = {frozenset(e) for e in graph.edges if (3, 2) not in e}
    assert set(run.passages) == reachable and set(run.passages.values()) == {2}


def test_tremaux_goes_out_through_a_boundary_gap_it_never_knew_about() -> None:
    maze = parse_maze("""\
o---o---o---o
|           |
o   o---o   o
|   |        
o   o---o   o
| S         |
o---o---o---o
""", allow_loops=True)
    run = walk(Tremaux(priority=[W, S, N, E]), maze)
    assert maze.exit == ((2, 1), "E")
    assert run.cells[-2:] == [(2, 1), (3, 1)] and run.failure is None  # out through the gap


# --- flood fill ----------------------------------------------------------------------------


def test_flood_counts_steps_with_unknown_sides_open_and_known_walls_in_the_way() -> None:
    cmap = CellMap()
    dist = flood(cmap, frozenset({(0, 0)}), (3, 3))
    assert dist == {(c, r): c + r for c in range(3) for r in range(3)}
    cmap.set((0, 0), E, Side.WALL)
    cmap.set((0, 1), E, Side.WALL)
    assert flood(cmap, frozenset({(0, 0)}), (3, 3))[(1, 0)] == 5  # round by the north row
    for r in range(3):
        cmap.set((0, r), E, Side.WALL)
    assert (1, 0) not in flood(cmap, frozenset({(0, 0)}), (3, 3))


def test_the_speed_path_has_the_fewest_cells_then_the_fewest_turns() -> None:
    cmap = CellMap()
    for cell in [(c, r) for c in range(3) for r in range(3)]:
        for side in SIDES:
            inside = 0 <= neighbour(cell, side)[0] < 3 and 0 <= neighbour(cell, side)[1] < 3
            cmap.set(cell, side, Side.OPEN if inside else Side.WALL)
    path = shortest_known_path(cmap, (0, 0), N, frozenset({(2, 2)}))
    assert len(path) == 5 and path in ([(0, 0), (0, 1), (0, 2), (1, 2), (2, 2)],
                                       [(0, 0), (1, 0), (2, 0), (2, 1), (2, 2)])
    assert path[1] == (0, 1)  # one turn, starting straight on
    cmap.set((0, 1), N, Side.UNKNOWN)  # not known open: not used
    cmap.set((0, 1), E, Side.UNKNOWN)
    assert shortest_known_path(cmap, (0, 0), N, frozenset({(2, 2)}))[1:3] == [(1, 0), (2, 0)]
    assert shortest_known_path(CellMap(), (0, 0), N, frozenset({(2, 2)})) is None


def test_floodfill_search_return_and_speed_run_on_200_loop_mazes() -> None:
    optimal = 0
    for maze in _mazes(200):
        ff = Floodfill(priority=NESW, start=maze.start, goals=maze.goal_cells)
        run = walk(ff, maze)
        assert run.failure is None and run.cells[-1] in maze.goal_cells, maze.name
        phases = [m for i, m in enumerate(run.modes) if i == 0 or run.modes[i - 1] != m]
        assert phases == ["EXPLORING", "RETURNING", "SPEED_RUN"], maze.name
        true_cells = len(build_world(maze).shortest_path_cells())
        speed_cells = len(run.cells) - run.modes.index("SPEED_RUN")
        assert speed_cells == len(ff.path) >= true_cells, maze.name
        known = shortest_known_path(run.cmap, maze.start, N, maze.goal_cells)
        if len(known) == true_cells:  # the explored map holds a true shortest path: it was taken
            optimal += 1
            assert speed_cells == true_cells, maze.name
    assert optimal >= 180


def test_floodfill_says_when_the_goal_cannot_be_reached() -> None:
    run = walk(Floodfill(priority=NESW, start=(0, 0), goals=frozenset({(3, 2)})), _walled_off_goal())
    assert run.failure is not None and run.failure.startswith("goal unreachable from cell")


# --- choosing a strategy -------------------------------------------------------------------


def test_by_priority_takes_a_single_side_else_the_first_by_priority() -> None:
    assert by_priority([S], NESW) is S
    assert by_priority([S, W, E], [W, S, E, N]) is W


@pytest.mark.parametrize("changes,message", [
    ({"strategy": "floodfill"}, "strategy floodfill needs goal_cells"),
    ({"strategy": "floodfill", "goal_cells": [(0, 0)]}, r"start_cell \(0, 0\) is one of the goal_cells"),
    ({"strategy": "tree"}, "strategy 'tree' is not a cell-map strategy"),
])
def test_a_strategy_that_cannot_run_is_refused_in_one_line(changes, message) -> None:
    config = msgspec.structs.replace(ControllerConfig(), **changes)
    with pytest.raises(ValueError, match=message) as info:
        make_strategy(config, NESW)
    assert "\n" not in str(info.value)


def test_make_strategy_builds_what_the_config_names() -> None:
    assert isinstance(make_strategy(ControllerConfig(strategy="tremaux"), NESW), Tremaux)
    ff = make_strategy(ControllerConfig(strategy="floodfill", start_cell=(1, 0), goal_cells=[(3, 3), (3, 4)]), NESW)
    assert isinstance(ff, Floodfill) and ff.start == (1, 0) and ff.goals == {(3, 3), (3, 4)}


# --- the visit tree ------------------------------------------------------------------------

RING = """\
o---o---o---o
|           |
o   o---o   o
| S         |
o---o---o---o
"""
"""Six cells round a post: the start (0, 0) is a corner, (1, 0) and (1, 1) corridors."""


def test_the_tree_of_a_ring_has_a_node_per_corner_and_a_dead_end_where_the_loop_closed() -> None:
    with_goal = parse_maze(RING.replace("|           |", "|     G     |"), allow_loops=True)
    maze = dataclasses.replace(with_goal, goal_cells=frozenset())  # no exit at all
    run = walk(Tremaux(priority=NESW), maze)
    assert run.failure == "maze fully explored, no exit"
    tree = run.tree.tree
    assert tree.build_tree_dict() == {
        "root": {"R_n2": "(R , E , D)", "M_n3": "(M , N , D)"},
        "R_n2": {},
        "M_n3": {"R_n4": "(R , E , D)"},
        "R_n4": {"R_n5": "(R , S , D)"},
        "R_n5": {"R_n6": "(R , W , D)"},
        "R_n6": {},
    }
    assert (tree.number_of_nodes, tree.number_of_dead_end) == (6, 5)
    assert {cell: node.name for cell, node in run.tree.node_at.items()} == {
        (0, 0): "root", (0, 1): "M_n3", (2, 1): "R_n4", (2, 0): "R_n5"}
    assert not run.tree.is_node((1, 0)) and not run.tree.is_node((1, 1))


def test_the_node_the_robot_heads_for_at_the_gate_is_final_and_its_branch_explored() -> None:
    maze = parse_maze(RING.replace("|           |", "|     G     |"), allow_loops=True)
    run = walk(Tremaux(priority=NESW), maze)
    assert run.cells[-2:] == [(0, 1), (1, 1)] and run.tree.tree.current.name == "R_n4"
    run.tree.finalize()
    assert run.tree.tree.build_tree_dict() == {
        "root": {"R_n2": "(R , E , O)", "M_n3": "(M , N , E)"},
        "R_n2": {},
        "M_n3": {"FINAL": "(R , E , F)"},
        "FINAL": {},
    }

"""Mazes with loops: a perfect maze plus k removed walls, classic start corner, 2x2 open centre goal."""

from __future__ import annotations

import networkx as nx
import pytest

from world.geometry import build_world
from world.loops import centre_goal, contest_mazes, generate_corridor_maze, generate_loop_maze
from world.maze_file import HEADING_DEG, format_maze, parse_maze


@pytest.mark.parametrize("size,loops,seed", [((16, 16), 0, 1), ((16, 16), 12, 2), ((16, 16), 40, 3),
                                             ((8, 5), 7, 4), ((3, 3), 1, 5), ((31, 20), 60, 6)])
def test_loop_maze_has_k_loops_closed_walls_and_the_contest_start_and_goal(size, loops, seed) -> None:
    width, height = size
    maze = generate_loop_maze(width=width, height=height, loops=loops, seed=seed)
    g = maze.graph()
    assert nx.is_connected(g)
    assert g.number_of_edges() - g.number_of_nodes() + 1 == loops + 1  # k loops + the goal room
    assert maze.boundary_gaps() == [] and maze.exit is None
    assert maze.start == (0, 0) and maze.open_sides((0, 0)) == ["N"]
    assert maze.start_heading_deg == HEADING_DEG["N"]
    goal = maze.goal_cells
    assert goal == centre_goal(width, height) and len(goal) == 4
    assert nx.is_connected(g.subgraph(goal)) and g.subgraph(goal).number_of_edges() == 4  # open inside
    text = format_maze(maze)
    assert text.count("G") == 4 and text.count("S") == 1
    assert parse_maze(text, allow_loops=True) == maze
    with pytest.raises(ValueError, match="loop"):
        parse_maze(text)  # the tree-only loader refuses it


def test_zero_loops_is_a_perfect_maze_once_the_goal_room_is_one_cell() -> None:
    maze = generate_loop_maze(loops=0, seed=9)
    g = nx.contracted_nodes(maze.graph(), *sorted(maze.goal_cells)[:2], self_loops=False)
    for cell in sorted(maze.goal_cells)[2:]:
        g = nx.contracted_nodes(g, sorted(maze.goal_cells)[0], cell, self_loops=False)
    assert nx.is_tree(nx.Graph(g))


def test_centre_goal_of_odd_and_even_sides() -> None:
    assert centre_goal(16, 16) == {(7, 7), (8, 7), (7, 8), (8, 8)}
    assert centre_goal(5, 3) == {(2, 1), (3, 1), (2, 2), (3, 2)}


def test_same_seed_same_maze_and_the_gate_is_the_goal_room() -> None:
    a = generate_loop_maze(loops=10, seed=7)
    assert a == generate_loop_maze(loops=10, seed=7) and a.name == "loops_16x16_k10_s7"
    assert a != generate_loop_maze(loops=10, seed=8)
    assert a != generate_loop_maze(loops=11, seed=7)
    world = build_world(a)
    x0, y0, x1, y1 = world.gate_box
    assert (x1 - x0, y1 - y0) == pytest.approx((2 * world.pitch_m - world.wall_m,) * 2)
    assert world.shortest_path_cells()[-1] in a.goal_cells


def test_contest_set_spans_5_to_40_loops() -> None:
    mazes = contest_mazes()
    assert len(mazes) == 40 and len({format_maze(m) for m in mazes}) == 40
    loops = [int(m.name.split("_k")[1].split("_")[0]) for m in mazes]
    assert loops[0] == 5 and loops[-1] == 40 and loops == sorted(loops)


@pytest.mark.parametrize("kwargs,message", [
    ({"width": 2, "loops": 0, "seed": 0}, "width=2 is out of range 3..64"),
    ({"height": 65, "loops": 0, "seed": 0}, "height=65 is out of range 3..64"),
    ({"width": 3, "height": 3, "loops": 5, "seed": 0}, r"loops=5 is out of range 0\.\.\d+ for a 3x3 maze"),
    ({"loops": -1, "seed": 0}, "loops=-1 is out of range"),
])
def test_refused_sizes_and_loop_counts_say_why_in_one_line(kwargs, message) -> None:
    with pytest.raises(ValueError, match=message) as info:
        generate_loop_maze(**kwargs)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("loops,seed", [(0, 1), (6, 1), (30, 4)])
def test_corridor_maze_has_k_loops_one_way_into_the_goal_room_and_long_corridors(loops, seed) -> None:
    maze = generate_corridor_maze(loops=loops, seed=seed)
    assert maze == generate_corridor_maze(loops=loops, seed=seed) and maze.name == f"corridors_16x16_k{loops}_s{seed}"
    g = maze.graph()
    assert nx.is_connected(g)
    assert g.number_of_edges() - g.number_of_nodes() + 1 == loops + 1  # k loops + the goal room
    assert maze.boundary_gaps() == [] and maze.start == (0, 0) and maze.open_sides((0, 0)) == ["N"]
    goal = maze.goal_cells
    assert goal == centre_goal(16, 16)
    assert sum(1 for a, b in g.edges if (a in goal) != (b in goal)) == 1  # the room is entered once
    # a backtracker's corridors: fewer junctions than Kruskal's maze of the same loops
    junctions = sum(1 for cell in g if g.degree(cell) >= 3)
    kruskal = generate_loop_maze(loops=loops, seed=seed).graph()
    assert junctions < sum(1 for cell in kruskal if kruskal.degree(cell) >= 3)
    assert parse_maze(format_maze(maze), allow_loops=True) == maze

"""Generated mazes: perfect (trees), one start in a dead end facing out, one exit far away."""

from __future__ import annotations

from pathlib import Path

import networkx as nx
import pytest

from world.generator import generate_maze
from world.maze_file import HEADING_DEG, STEP, format_maze, load_maze, parse_maze

MAZES = Path(__file__).resolve().parents[2] / "mazes"


def _sizes() -> list[tuple[int, int, int]]:
    return [(2 + (k * 7) % 31, 2 + (k * 11) % 31, k) for k in range(200)]


def test_200_seeded_mazes_are_trees_with_one_start_and_one_exit() -> None:
    sizes = _sizes()
    assert {w for w, _, _ in sizes} >= {2, 32} and {h for _, h, _ in sizes} >= {2, 32}
    for width, height, seed in sizes:
        maze = generate_maze(width=width, height=height, seed=seed)
        g = maze.graph()
        assert nx.is_tree(g), (width, height, seed)
        text = format_maze(maze)
        assert sum(text.count(m) for m in "S^>v<") == 1
        gaps = maze.boundary_gaps()
        assert gaps == [maze.exit]
        assert maze.exit[0] != maze.start
        # start: a dead end, facing its only opening
        assert g.degree[maze.start] == 1
        (side,) = maze.open_sides(maze.start)
        assert maze.start_heading_deg == HEADING_DEG[side]
        # exit: a boundary cell as far from the start as any boundary cell
        depth = nx.single_source_shortest_path_length(g, maze.start)
        boundary = [c for c in g if c != maze.start and (c[0] in (0, width - 1) or c[1] in (0, height - 1))]
        assert depth[maze.exit[0]] == max(depth[c] for c in boundary)
        assert parse_maze(text) == maze


def test_same_seed_same_maze_other_seed_other_maze() -> None:
    a = generate_maze(width=10, height=7, seed=5)
    assert a == generate_maze(width=10, height=7, seed=5)
    assert a != generate_maze(width=10, height=7, seed=6)
    assert a.name == "gen_10x7_s5"


def test_one_wide_mazes_and_refused_sizes() -> None:
    corridor = generate_maze(width=1, height=5, seed=0)
    assert nx.is_tree(corridor.graph()) and corridor.start in {(0, 0), (0, 4)}
    assert {corridor.start, corridor.exit[0]} == {(0, 0), (0, 4)}
    with pytest.raises(ValueError, match="1x1"):
        generate_maze(width=1, height=1, seed=0)
    with pytest.raises(ValueError, match="width=65 is out of range 1..64"):
        generate_maze(width=65, height=4, seed=0)


@pytest.mark.parametrize(("w", "h", "seed"), [(4, 4, 1), (8, 8, 3), (12, 12, 7), (16, 16, 11)])
def test_shipped_mazes_are_the_generators_output(w: int, h: int, seed: int) -> None:
    path = MAZES / f"gen_{w}x{h}_s{seed}.txt"
    assert path.read_text() == format_maze(generate_maze(width=w, height=h, seed=seed))
    assert load_maze(path).name == path.stem


def test_start_faces_into_the_maze() -> None:
    maze = generate_maze(width=6, height=6, seed=2)
    side = next(s for s, deg in HEADING_DEG.items() if deg == maze.start_heading_deg)
    dc, dr = STEP[side]
    assert (maze.start[0] + dc, maze.start[1] + dr) in maze.graph()[maze.start]

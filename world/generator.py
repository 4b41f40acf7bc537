"""Seeded perfect mazes: a random spanning tree of the grid, start in a dead end, exit far away.

The tree is networkx's minimum spanning tree of the grid graph under seeded random edge
weights (randomised Kruskal). ``networkx.random_spanning_tree`` would sample uniformly but needs
scipy and computes Kirchhoff determinants per edge — minutes for one 32 x 32 maze.
The start is a dead-end cell (the robot's back against a wall, SPEC §2) facing its opening;
the exit gate is a gap in the outer wall of the boundary cell farthest from the start.
"""

from __future__ import annotations

import networkx as nx
import numpy as np

from world.maze_file import HEADING_DEG, MAX_SIDE, STEP, Maze


def generate_maze(*, width: int, height: int, seed: int) -> Maze:
    """A perfect width x height maze, the same for the same seed."""
    for label, side in (("width", width), ("height", height)):
        if not 1 <= side <= MAX_SIDE:
            raise ValueError(f"maze {label}={side} is out of range 1..{MAX_SIDE}")
    if width * height < 2:
        raise ValueError("a 1x1 maze has no room for an exit apart from the start cell")
    rng = np.random.default_rng(seed)
    grid = nx.grid_2d_graph(width, height)  # nodes (column, row)
    for (a, b), weight in zip(grid.edges, rng.random(grid.number_of_edges())):
        grid.edges[a, b]["weight"] = weight
    tree = nx.minimum_spanning_tree(grid, algorithm="kruskal")

    h = np.ones((height + 1, width), dtype=bool)
    v = np.ones((height, width + 1), dtype=bool)
    for (c1, r1), (c2, r2) in tree.edges:
        if r1 == r2:
            v[r1, max(c1, c2)] = False
        else:
            h[max(r1, r2), c1] = False

    dead_ends = sorted(cell for cell, degree in tree.degree if degree == 1)
    start = dead_ends[int(rng.integers(len(dead_ends)))]
    (neighbour,) = tree[start]
    opening = next(s for s, (dc, dr) in STEP.items() if (start[0] + dc, start[1] + dr) == neighbour)

    depth = nx.single_source_shortest_path_length(tree, start)
    boundary = [cell for cell in tree if cell != start and _on_boundary(cell, width, height)]
    exit_cell = max(sorted(boundary), key=lambda cell: depth[cell])
    c, r = exit_cell
    outer = [s for s, (dc, dr) in STEP.items() if not (0 <= c + dc < width and 0 <= r + dr < height)]
    exit_side: str = outer[int(rng.integers(len(outer)))]
    if exit_side in ("N", "S"):
        h[r + (exit_side == "N"), c] = False
    else:
        v[r, c + (exit_side == "E")] = False

    return Maze(
        width=width, height=height, h_walls=h, v_walls=v, start=start,
        start_heading_deg=HEADING_DEG[opening], exit=(exit_cell, exit_side),
        name=f"gen_{width}x{height}_s{seed}",
    )


def _on_boundary(cell: tuple[int, int], width: int, height: int) -> bool:
    return cell[0] in (0, width - 1) or cell[1] in (0, height - 1)

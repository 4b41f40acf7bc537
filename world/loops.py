"""Seeded mazes with loops, micromouse style: a perfect maze plus k removed walls, goal in the centre.

Like the classic contests: the start is the south-west corner cell, walled on three sides and
facing north; the goal is the 2 x 2 block of cells in the centre, open inside, marked ``G``
(the gate region is their bounding box); the outer wall is closed. The perfect maze is a
randomised Kruskal spanning tree in which the four goal cells count as one (so the centre is
a single open room); then k interior walls, drawn at random among those still standing and not
around the start cell, are removed. Each removal closes one loop, so the cell graph has k + 1
independent cycles (the goal room is the other one). ``format_maze`` writes it as a file.
"""

from __future__ import annotations

import numpy as np

from world.maze_file import HEADING_DEG, MAX_SIDE, Cell, Maze

START: Cell = (0, 0)
MIN_SIDE = 3
"""The smallest side that leaves the start corner outside the centre goal."""


def centre_goal(width: int, height: int) -> frozenset[Cell]:
    """The 2 x 2 block of cells in the centre (west/south of the middle when a side is odd)."""
    c0, r0 = (width - 1) // 2, (height - 1) // 2
    return frozenset((c0 + dc, r0 + dr) for dc in (0, 1) for dr in (0, 1))


def generate_loop_maze(*, width: int = 16, height: int = 16, loops: int, seed: int) -> Maze:
    """A width x height maze with ``loops`` walls removed from a perfect one, the same per seed."""
    for label, side in (("width", width), ("height", height)):
        if not MIN_SIDE <= side <= MAX_SIDE:
            raise ValueError(f"loop maze {label}={side} is out of range {MIN_SIDE}..{MAX_SIDE}")
    rng = np.random.default_rng(seed)
    goal = centre_goal(width, height)
    h = np.ones((height + 1, width), dtype=bool)  # h[j, c]: wall below row j of column c
    v = np.ones((height, width + 1), dtype=bool)  # v[r, i]: wall left of column i in row r
    parent = {cell: cell for cell in ((c, r) for c in range(width) for r in range(height))}

    def find(cell: Cell) -> Cell:
        while parent[cell] != cell:
            parent[cell] = parent[parent[cell]]
            cell = parent[cell]
        return cell

    def join(a: Cell, b: Cell) -> bool:
        ra, rb = find(a), find(b)
        if ra == rb:
            return False
        parent[ra] = rb
        return True

    edges = _interior_edges(width, height)
    for a, b in edges:
        if a in goal and b in goal:
            join(a, b)
            _open(h, v, a, b)
    start_east = (START, (START[0] + 1, START[1]))
    for k in rng.permutation(len(edges)):
        a, b = edges[k]
        if (a, b) != start_east and join(a, b):
            _open(h, v, a, b)
    closed = [(a, b) for a, b in edges if _closed(h, v, a, b) and START not in (a, b)]
    _open_some(h, v, closed, loops=loops, rng=rng, size=f"{width}x{height}")
    return Maze(width=width, height=height, h_walls=h, v_walls=v, start=START,
                start_heading_deg=HEADING_DEG["N"], goal_cells=goal,
                name=f"loops_{width}x{height}_k{loops}_s{seed}")


def generate_corridor_maze(*, width: int = 16, height: int = 16, loops: int, seed: int) -> Maze:
    """A classic-contest layout: long winding corridors (a depth-first backtracker instead of
    Kruskal), the centre room with a single entrance, then ``loops`` walls removed away from the
    start and the room; the same per seed."""
    for label, side in (("width", width), ("height", height)):
        if not MIN_SIDE <= side <= MAX_SIDE:
            raise ValueError(f"corridor maze {label}={side} is out of range {MIN_SIDE}..{MAX_SIDE}")
    rng = np.random.default_rng(seed)
    goal = centre_goal(width, height)
    h = np.ones((height + 1, width), dtype=bool)
    v = np.ones((height, width + 1), dtype=bool)
    edges = _interior_edges(width, height)
    for a, b in edges:
        if a in goal and b in goal:
            _open(h, v, a, b)
    north = (START[0], START[1] + 1)
    _open(h, v, START, north)
    seen, stack = {START, north}, [north]
    while stack:
        c, r = stack[-1]
        ahead = [(c + dc, r + dr) for dc, dr in ((1, 0), (-1, 0), (0, 1), (0, -1))]
        ahead = [n for n in ahead if 0 <= n[0] < width and 0 <= n[1] < height and n not in seen]
        if not ahead:
            stack.pop()
            continue
        nxt = ahead[int(rng.integers(len(ahead)))]
        a, b = min((c, r), nxt), max((c, r), nxt)
        _open(h, v, a, b)
        if nxt in goal:
            seen |= goal  # one way into the room; the search goes on from beyond the far corridors
            continue
        seen.add(nxt)
        stack.append(nxt)
    closed = [(a, b) for a, b in edges if _closed(h, v, a, b) and START not in (a, b) and not {a, b} & goal]
    _open_some(h, v, closed, loops=loops, rng=rng, size=f"{width}x{height}")
    return Maze(width=width, height=height, h_walls=h, v_walls=v, start=START,
                start_heading_deg=HEADING_DEG["N"], goal_cells=goal,
                name=f"corridors_{width}x{height}_k{loops}_s{seed}")


def _open_some(h: np.ndarray, v: np.ndarray, closed: list[tuple[Cell, Cell]], *, loops: int,
               rng: np.random.Generator, size: str) -> None:
    """Open ``loops`` of the closed walls, drawn by rng: each one closes a loop."""
    if not 0 <= loops <= len(closed):
        raise ValueError(f"loops={loops} is out of range 0..{len(closed)} for a {size} maze")
    for k in sorted(rng.choice(len(closed), size=loops, replace=False)):
        _open(h, v, *closed[k])


def _interior_edges(width: int, height: int) -> list[tuple[Cell, Cell]]:
    """Every pair of neighbouring cells, west/south cell first, in a fixed order."""
    east = [((c, r), (c + 1, r)) for r in range(height) for c in range(width - 1)]
    north = [((c, r), (c, r + 1)) for r in range(height - 1) for c in range(width)]
    return east + north


def _open(h: np.ndarray, v: np.ndarray, a: Cell, b: Cell) -> None:
    if a[1] == b[1]:
        v[a[1], b[0]] = False
    else:
        h[b[1], a[0]] = False


def _closed(h: np.ndarray, v: np.ndarray, a: Cell, b: Cell) -> bool:
    return bool(v[a[1], b[0]] if a[1] == b[1] else h[b[1], a[0]])


def contest_mazes(count: int = 40, *, size: int = 16) -> list[Maze]:
    """The acceptance set of mazes with loops: ``count`` seeded size x size mazes, loops from 5 to 40."""
    return [generate_loop_maze(width=size, height=size, loops=5 + (35 * i) // max(count - 1, 1), seed=i)
            for i in range(count)]

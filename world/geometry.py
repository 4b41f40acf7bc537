"""The metric world of a maze: wall boxes in metres, the exit gate's region and the start pose.

Coordinates: x east, y north, origin at the south-west outer corner of the post grid. With
pitch = corridor + wall, post (i, j) occupies [i*pitch, i*pitch + wall] in x and
[j*pitch, j*pitch + wall] in y, and the free square of cell (c, r) lies between its posts.
Every post is solid, even where no wall touches it (SPEC §2: between two open cells a side
sensor sees a post for a moment). Collinear consecutive wall segments are merged into one box,
so the box count stays linear in the cells and far below the number of unit walls.
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass

import numpy as np

from world.dimensions import CORRIDOR_M, CORRIDOR_RANGE_M, MIN_WALL_M, WALL_M, cell_pitch_m, junction_distance_m
from world.maze_file import STEP, Cell, Maze


@dataclass(frozen=True, kw_only=True, eq=False)
class World:
    """A maze in metres: axis-aligned wall boxes [xmin, ymin, xmax, ymax], gate box, start pose."""

    maze: Maze
    corridor_m: float
    wall_m: float
    pitch_m: float
    wall_boxes: np.ndarray
    """(N, 4) float64, one row per merged wall run (with its posts) or isolated post."""
    gate_box: np.ndarray
    """(4,) the region whose overlap with the robot's footprint means "goal": the filled exit gap,
    or the bounding box of the G cells."""
    start_pose: tuple[float, float, float]
    """(x_m, y_m, yaw_rad): the start cell's centre and heading."""

    @property
    def junction_distance_m(self) -> float:
        """How far past a side opening the junction centre lies (world.dimensions)."""
        return junction_distance_m(corridor_m=self.corridor_m)

    def cell_center(self, cell: Cell) -> tuple[float, float]:
        """Centre of cell (c, r) in metres."""
        half = self.wall_m + self.corridor_m / 2.0
        return cell[0] * self.pitch_m + half, cell[1] * self.pitch_m + half

    def cell_at(self, x_m: float, y_m: float) -> Cell | None:
        """The cell whose pitch-sized square (centred on the cell centre) holds the point, or None."""
        c = math.floor((x_m - self.wall_m / 2.0) / self.pitch_m)
        r = math.floor((y_m - self.wall_m / 2.0) / self.pitch_m)
        if 0 <= c < self.maze.width and 0 <= r < self.maze.height:
            return c, r
        return None

    def shortest_path_cells(self) -> list[Cell]:
        """Cells from the start to the nearest exit cell along the maze's corridors."""
        # Breadth first, neighbours in the maze's order: of equally short paths, the one a
        # unit-weight Dijkstra over maze.graph() finds.
        adjacent = self.maze.neighbours()
        start = self.maze.start
        came_from: dict[Cell, Cell | None] = {start: None}
        lengths = {start: 0}
        queue = collections.deque([start])
        while queue:
            cell = queue.popleft()
            for nxt in adjacent[cell]:
                if nxt not in came_from:
                    came_from[nxt] = cell
                    lengths[nxt] = lengths[cell] + 1
                    queue.append(nxt)
        reachable = [cell for cell in self.maze.exit_cells if cell in lengths]
        step: Cell | None = min(reachable, key=lambda cell: (lengths[cell], cell))
        path: list[Cell] = []
        while step is not None:
            path.append(step)
            step = came_from[step]
        return path[::-1]

    def shortest_path_m(self) -> float:
        """Centre-to-centre length of the shortest path, plus half a pitch out through a gap exit."""
        cells = self.shortest_path_cells()
        out = 0.5 * self.pitch_m if self.maze.exit is not None else 0.0
        return (len(cells) - 1) * self.pitch_m + out


def build_world(maze: Maze, *, corridor_m: float = CORRIDOR_M, wall_m: float = WALL_M) -> World:
    """Turn a maze into metric geometry; refuse dimensions outside the report's ranges."""
    lo, hi = CORRIDOR_RANGE_M
    if not lo <= corridor_m <= hi:
        raise ValueError(f"corridor_m={corridor_m} is outside the report's range {lo}..{hi} m")
    if not wall_m >= MIN_WALL_M:
        raise ValueError(f"wall_m={wall_m} is below the report's minimum {MIN_WALL_M} m")
    pitch = cell_pitch_m(corridor_m=corridor_m, wall_m=wall_m)
    boxes = _wall_boxes(maze, pitch, wall_m)
    boxes.setflags(write=False)
    gate = _gate_box(maze, pitch, wall_m)
    gate.setflags(write=False)
    half = wall_m + corridor_m / 2.0
    c, r = maze.start
    start = (c * pitch + half, r * pitch + half, math.radians(maze.start_heading_deg))
    return World(
        maze=maze, corridor_m=corridor_m, wall_m=wall_m, pitch_m=pitch,
        wall_boxes=boxes, gate_box=gate, start_pose=start,
    )


def _runs(flags: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs [a, b] (inclusive) of True in a 1-D bool array."""
    runs, a = [], None
    for k, on in enumerate(flags):
        if on and a is None:
            a = k
        elif not on and a is not None:
            runs.append((a, k - 1))
            a = None
    if a is not None:
        runs.append((a, len(flags) - 1))
    return runs


def _wall_boxes(maze: Maze, pitch: float, wall: float) -> np.ndarray:
    """Merged horizontal runs, merged vertical runs, then every post no wall touches."""
    h, v = maze.h_walls, maze.v_walls
    rows: list[tuple[float, float, float, float]] = []
    for j in range(maze.height + 1):
        for a, b in _runs(h[j]):
            rows.append((a * pitch, j * pitch, (b + 1) * pitch + wall, j * pitch + wall))
    for i in range(maze.width + 1):
        for a, b in _runs(v[:, i]):
            rows.append((i * pitch, a * pitch, i * pitch + wall, (b + 1) * pitch + wall))
    touched = np.zeros((maze.width + 1, maze.height + 1), dtype=bool)  # [post i, post j]
    touched[:-1, :] |= h.T
    touched[1:, :] |= h.T
    touched[:, :-1] |= v.T
    touched[:, 1:] |= v.T
    for i, j in zip(*np.nonzero(~touched)):
        rows.append((i * pitch, j * pitch, i * pitch + wall, j * pitch + wall))
    return np.array(rows, dtype=np.float64).reshape(-1, 4)


def _gate_box(maze: Maze, pitch: float, wall: float) -> np.ndarray:
    """The filled exit gap, or the bounding box of the G cells' free squares."""
    if maze.exit is not None:
        (c, r), side = maze.exit
        dc, dr = STEP[side]
        if dc == 0:
            j = r + (1 if dr > 0 else 0)
            box = (c * pitch + wall, j * pitch, (c + 1) * pitch, j * pitch + wall)
        else:
            i = c + (1 if dc > 0 else 0)
            box = (i * pitch, r * pitch + wall, i * pitch + wall, (r + 1) * pitch)
        return np.array(box, dtype=np.float64)
    cs = [c for c, _ in maze.goal_cells]
    rs = [r for _, r in maze.goal_cells]
    box = (min(cs) * pitch + wall, min(rs) * pitch + wall, (max(cs) + 1) * pitch, (max(rs) + 1) * pitch)
    return np.array(box, dtype=np.float64)

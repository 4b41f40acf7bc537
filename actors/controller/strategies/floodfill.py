"""Micromouse flood fill: goal cells known, distances re-flooded on every new wall, then a speed run.

Search run: every cell's distance to the goal is its step count on the map with every side not
yet sensed taken as open (an optimistic map); the robot moves to the open neighbour with the
lowest distance (straight on first, then the priority list), and the distances are flooded
again whenever the map has changed. Reaching a goal cell, the same is done toward the start
(the way back explores other corridors). Back at the start, the speed run follows the shortest
path over sides known to be open only (fewest cells, then fewest turns); the run ends at the
gate on that run — the gate seen on the search run does not end it.

The map's extent is not known: cells are in columns and rows from 0, and the flood covers the
cells up to the farthest one sensed, visited or targeted, growing a ring at a time when the
robot's cell cannot reach the target inside it.
"""

from __future__ import annotations

import heapq
import logging
from collections import deque

from actors.controller.cellmap import SIDES, CellMap, Side, neighbour, side_toward
from actors.controller.enums import ControllerFailure
from actors.controller.strategies.cell import CellStrategy
from bridge.messages import ControllerConfig
from world.enums import Compass
from world.dimensions import MAX_SIDE, Cell

log = logging.getLogger("controller")

SEARCH, RETURN, SPEED_RUN = "EXPLORING", "RETURNING", "SPEED_RUN"


def flood(cmap: CellMap, targets: frozenset[Cell], size: tuple[int, int]) -> dict[Cell, int]:
    """Step counts to the nearest target inside columns 0..size[0]-1 and rows 0..size[1]-1, every
    side not known as a wall taken as open; unreachable cells are absent."""
    width, height = size
    dist = {cell: 0 for cell in targets}
    queue = deque(targets)
    while queue:
        cell = queue.popleft()
        for side in SIDES:
            nxt = neighbour(cell, side)
            if (nxt not in dist and 0 <= nxt[0] < width and 0 <= nxt[1] < height
                    and cmap.get(cell, side) is not Side.WALL):
                dist[nxt] = dist[cell] + 1
                queue.append(nxt)
    return dist


def shortest_known_path(cmap: CellMap, start: Cell, heading: Compass,
                        goals: frozenset[Cell]) -> list[Cell] | None:
    """The start-to-goal cells over sides known to be open: fewest cells, then fewest turns."""
    best: dict[tuple[Cell, Compass], tuple[int, int]] = {(start, heading): (0, 0)}
    came: dict[tuple[Cell, Compass], tuple[Cell, Compass] | None] = {(start, heading): None}
    queue = [(0, 0, start, heading.value)]
    while queue:
        cells, turns, cell, facing_deg = heapq.heappop(queue)
        facing = Compass(facing_deg)
        if (cells, turns) > best[(cell, facing)]:
            continue
        if cell in goals:
            path: list[Cell] = []
            state: tuple[Cell, Compass] | None = (cell, facing)
            while state is not None:
                path.append(state[0])
                state = came[state]
            return path[::-1]
        for side in cmap.open_sides(cell):
            state = (neighbour(cell, side), side)
            cost = (cells + 1, turns + (side is not facing))
            if cost < best.get(state, (1 << 30, 0)):
                best[state], came[state] = cost, (cell, facing)
                heapq.heappush(queue, (*cost, state[0], side.value))
    return None


class Floodfill(CellStrategy):
    """Micromouse flood fill to the G cells, back to the start, then a speed run ending at the gate.

    It keeps the three phases of a micromouse run: search, return to the start, speed run.
    """

    name = "floodfill"
    knows_goal = True

    def __init__(self, *, priority: list[Compass], start: Cell, goals: frozenset[Cell]) -> None:
        super().__init__(priority=priority)
        self.start = start
        self.goals = goals
        self.mode = SEARCH
        self.path: list[Cell] = []
        """The speed run's cells, start to goal (set when the speed run begins)."""
        self._flooded: tuple[int, frozenset[Cell], tuple[int, int]] | None = None
        self._size = (0, 0)
        """The flood's extent: it only grows."""
        self._dist: dict[Cell, int] = {}

    @classmethod
    def for_cells(cls, *, config: ControllerConfig, priority: list[Compass]) -> Floodfill:
        """The run's flood fill: ValueError (one line) without goal cells or with the start in them."""
        if not config.goal_cells:
            raise ValueError(f"strategy {cls.name} needs goal_cells (the G cells of a micromouse maze file)")
        start = (int(config.start_cell[0]), int(config.start_cell[1]))
        goals = frozenset((int(cell[0]), int(cell[1])) for cell in config.goal_cells)
        if start in goals:
            raise ValueError(f"start_cell {start} is one of the goal_cells")
        return cls(priority=priority, start=start, goals=goals)

    @property
    def final(self) -> bool:
        return self.mode == SPEED_RUN

    def decide(self, cell: Cell, came_from: Compass | None, cmap: CellMap, heading: Compass) -> Compass:
        if self.mode == SEARCH and cell in self.goals:
            self.mode = RETURN
            log.info("goal cell %s reached on the search run: back to the start %s", cell, self.start)
        if self.mode == RETURN and cell == self.start:
            path = shortest_known_path(cmap, cell, heading, self.goals)
            if path is None:
                raise ControllerFailure("no known path from the start to the goal for the speed run")
            self.mode, self.path = SPEED_RUN, path
            log.info("SPEED RUN: %d cells along the shortest known path", len(path) - 1)
        if self.mode == SPEED_RUN:
            return self._follow(cell, cmap)
        targets = self.goals if self.mode == SEARCH else frozenset({self.start})
        dist = self._distances(cmap, targets, cell)
        sides = [s for s in cmap.open_sides(cell) if neighbour(cell, s) in dist]
        if not sides:
            raise ControllerFailure(f"goal unreachable from cell {cell} on the map sensed so far")
        order = [heading] + [s for s in self.priority if s is not heading]
        return min(sides, key=lambda s: (dist[neighbour(cell, s)], order.index(s)))

    def _follow(self, cell: Cell, cmap: CellMap) -> Compass:
        if cell not in self.path[:-1]:
            raise ControllerFailure(f"speed run: cell {cell} is not on the planned path")
        nxt = self.path[self.path.index(cell) + 1]
        side = side_toward(cell, nxt)
        if not cmap.is_open(cell, side):
            raise ControllerFailure(f"speed run: the way {side.name} from cell {cell} is not open")
        return side

    def _distances(self, cmap: CellMap, targets: frozenset[Cell], cell: Cell) -> dict[Cell, int]:
        """The flood for the current map, done again when the map or the targets changed."""
        cells = cmap.visited | targets | {self.start, cell}
        size = (max(max(c for c, _ in cells) + 1, self._size[0]), max(max(r for _, r in cells) + 1, self._size[1]))
        if (cmap.walls_version, targets, size) != self._flooded or cell not in self._dist:
            dist = flood(cmap, targets, size)
            while cell not in dist and max(size) <= MAX_SIDE:
                size = (size[0] + 1, size[1] + 1)
                dist = flood(cmap, targets, size)
            self._size, self._dist = size, dist
            self._flooded = (cmap.walls_version, targets, size)
        return self._dist

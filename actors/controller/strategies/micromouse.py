"""Contest flood fill: search until the shortest route is proven, back to the start, speed run.

The search floods toward the goal cells as ``floodfill`` does (unknown sides taken as open). Once
a goal cell has been reached it goes on until the route is proven: K, the shortest start-to-goal
route over sides known to be open, is proven shortest when the flood through unknown sides
finds nothing shorter from the start. Until then the robot drives to the nearest cell (by the
optimistic flood from where it is, plus that cell's distance to the start: the way home explores
it) that is not visited yet and lies on a route shorter than K. Proven, it returns to the start
over sides known to be open (no unknown side can help any more) and speed-runs the route:
straight runs are driven through without stopping, the robot stops only to turn. Decisions say
EXPLORING during the search, RETURNING on the way back, SPEED_RUN.

The maze's extent is taken as what was sensed, and at least as far beyond the goal cells as the
start lies before them (the goal of a contest maze is its centre).
"""

from __future__ import annotations

import logging
from collections import deque

from actors.controller.cellmap import CellMap, neighbour
from actors.controller.enums import ControllerFailure
from actors.controller.strategies.floodfill import RETURN, SEARCH, SPEED_RUN, Floodfill, flood, shortest_known_path
from world.enums import Compass
from world.dimensions import Cell

log = logging.getLogger("controller")


def known_flood(cmap: CellMap, source: Cell) -> dict[Cell, int]:
    """Step counts from source over sides known to be open."""
    dist = {source: 0}
    queue = deque([source])
    while queue:
        cell = queue.popleft()
        for side in cmap.open_sides(cell):
            nxt = neighbour(cell, side)
            if nxt not in dist:
                dist[nxt] = dist[cell] + 1
                queue.append(nxt)
    return dist


class Micromouse(Floodfill):
    """Flood fill searching until its route is proven shortest, back to the start, then a speed run.

    Contest scoring: the search (to the goal, on until the route is proven, back to the start)
    and the speed run are timed apart.
    """

    name = "micromouse"
    knows_goal = True

    def __init__(self, *, priority: list[Compass], start: Cell, goals: frozenset[Cell]) -> None:
        super().__init__(priority=priority, start=start, goals=goals)
        self.reached_goal = False
        self.proven = False
        self._target: Cell | None = None

    def decide(self, cell: Cell, came_from: Compass | None, cmap: CellMap, heading: Compass) -> Compass:
        if cell in self.goals and not self.reached_goal:
            self.reached_goal = True
            log.info("goal cell %s reached on the search run: on until the route is proven", cell)
        if self.reached_goal and not self.proven and self._is_proven(cmap):
            self.proven, self.mode = True, RETURN
            log.info("route proven shortest (%d cells) at cell %s: back to the start %s",
                     len(self._route(cmap)) - 1, cell, self.start)
        if self.mode == RETURN and cell == self.start:
            path = shortest_known_path(cmap, cell, heading, self.goals)
            if path is None:
                raise ControllerFailure("no known path from the start to the goal for the speed run")
            self.mode, self.path = SPEED_RUN, path
            log.info("SPEED RUN: %d cells along the proven shortest path", len(path) - 1)
        if self.mode == SPEED_RUN:
            return self._follow(cell, cmap)
        if self.proven:
            return self._side(cell, cmap, heading, known_flood(cmap, self.start))
        targets = self.goals if not self.reached_goal else frozenset({self._explore_target(cell, cmap)})
        return self._side(cell, cmap, heading, self._distances(cmap, targets, cell))

    def _side(self, cell: Cell, cmap: CellMap, heading: Compass, dist: dict[Cell, int]) -> Compass:
        """The open side whose neighbour is nearest by dist (ties: straight on, then priority)."""
        sides = [s for s in cmap.open_sides(cell) if neighbour(cell, s) in dist]
        if not sides:
            raise ControllerFailure(f"no way on from cell {cell} on the map sensed so far")
        order = [heading] + [s for s in self.priority if s is not heading]
        return min(sides, key=lambda s: (dist[neighbour(cell, s)], order.index(s)))

    def _extent(self, cmap: CellMap) -> tuple[int, int]:
        """The cells the optimistic floods cover: the sensed extent, and the goal as the centre."""
        far_c = max(c for c, _ in self.goals) + min(c for c, _ in self.goals) - self.start[0] + 1
        far_r = max(r for _, r in self.goals) + min(r for _, r in self.goals) - self.start[1] + 1
        width, height = cmap.extent()
        return max(width, far_c, self._size[0]), max(height, far_r, self._size[1])

    def _route(self, cmap: CellMap) -> list[Cell]:
        return shortest_known_path(cmap, self.start, Compass.NORTH, self.goals) or []

    def _is_proven(self, cmap: CellMap) -> bool:
        """Whether no route through unknown sides can be shorter than the best known one."""
        known = known_flood(cmap, self.start)
        best = min((known[g] for g in self.goals if g in known), default=None)
        if best is None:
            return False
        optimistic = flood(cmap, frozenset({self.start}), self._extent(cmap))
        return min(optimistic.get(g, best) for g in self.goals) >= best

    def _explore_target(self, cell: Cell, cmap: CellMap) -> Cell:
        """The unvisited cell on a possibly shorter route nearest from here, counting its way home."""
        known = known_flood(cmap, self.start)
        best = min(known[g] for g in self.goals if g in known)
        size = self._extent(cmap)
        from_start = flood(cmap, frozenset({self.start}), size)
        to_goal = flood(cmap, self.goals, size)
        here = flood(cmap, frozenset({cell}), size)
        route = [c for c in from_start if c in to_goal and c in here and c not in cmap.visited
                 and from_start[c] + to_goal[c] < best]
        if not route:
            raise ControllerFailure(f"route not proven at cell {cell}, yet no cell left that could shorten it")
        if self._target not in route:
            self._target = min(route, key=lambda c: (here[c] + from_start[c], here[c], c))
        return self._target

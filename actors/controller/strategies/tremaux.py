"""Trémaux's rule on the cell graph: depth-first search with passage marks, exit unknown.

Every side between two cells is a passage, marked once each time the robot leaves through it.
Arriving in a cell never seen before, take an unmarked passage (by the priority list), or go
back if there is none. Arriving in a cell already seen through a passage marked once — a new
passage closed a loop — go straight back. Otherwise take an unmarked passage, else the one
marked once. A passage marked twice is never entered, so every passage is walked at most twice
and the search ends: at the exit gate, or back at the start with nothing left ("maze fully
explored, no exit"). On a perfect maze this is the report's depth-first search move for move.
"""

from __future__ import annotations

import logging

from actors.controller.cellmap import CellMap, neighbour
from actors.controller.enums import ControllerFailure
from actors.controller.strategies.cell import CellStrategy, by_priority
from world.enums import Compass
from world.dimensions import Cell

log = logging.getLogger("controller")


class Tremaux(CellStrategy):
    """Depth-first search with passage marks: any maze, the exit unknown; the run ends at the gate.

    It keeps the passage marks and the visited cells of one run.
    """

    name = "tremaux"

    def __init__(self, *, priority: list[Compass]) -> None:
        super().__init__(priority=priority)
        self.marks: dict[frozenset[Cell], int] = {}
        self.seen: set[Cell] = set()

    def _marks(self, cell: Cell, side: Compass) -> int:
        return self.marks.get(frozenset((cell, neighbour(cell, side))), 0)

    def decide(self, cell: Cell, came_from: Compass | None, cmap: CellMap, heading: Compass) -> Compass:
        new = cell not in self.seen
        self.seen.add(cell)
        sides = cmap.open_sides(cell)
        unmarked = [s for s in sides if s is not came_from and self._marks(cell, s) == 0]
        if came_from is not None and not new and self._marks(cell, came_from) == 1:
            choice = came_from
            log.debug("cell %s seen before: the passage closed a loop, back %s", cell, choice.name)
        elif unmarked:
            choice = by_priority(unmarked, self.priority)
        elif came_from is not None and new:
            choice = came_from  # a dead end
        else:
            once = [s for s in sides if self._marks(cell, s) == 1]
            if not once:
                raise ControllerFailure("maze fully explored, no exit")
            choice = by_priority(once, self.priority)
        edge = frozenset((cell, neighbour(cell, choice)))
        self.marks[edge] = self.marks.get(edge, 0) + 1
        self.mode = "EXPLORING" if self.marks[edge] == 1 else "ESCAPING"
        return choice

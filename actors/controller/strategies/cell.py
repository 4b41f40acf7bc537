"""The base of cell-map strategies: the cell controller asks one which side to leave each cell by.

A subclass with a ``name`` is a strategy (``registry``): CellController runs it, building one
with ``for_cells`` at Start and asking its ``decide`` at every cell the robot reaches.
"""

from __future__ import annotations

from typing import ClassVar

from actors.controller.cell_controller import CellController
from actors.controller.cellmap import CellMap
from world.enums import Compass
from actors.controller.strategies.registry import CellDecider, ControllerFactory, Strategy
from bridge.messages import ControllerConfig
from world.dimensions import Cell


class CellStrategy(Strategy):
    """A strategy that decides cell by cell on the sensed cell map (a CellDecider)."""

    controller: ClassVar[ControllerFactory] = CellController

    def __init__(self, *, priority: list[Compass]) -> None:
        self.priority = priority
        self.mode = "EXPLORING"
        """The phase, for the Decision messages (EXPLORING, ESCAPING, RETURNING, SPEED_RUN)."""

    @property
    def final(self) -> bool:
        """Whether passing the exit gate now ends the run (by default: always)."""
        return True

    def decide(self, cell: Cell, came_from: Compass | None, cmap: CellMap, heading: Compass) -> Compass:
        """The side of cell to leave through (CellDecider.decide)."""
        raise NotImplementedError

    @classmethod
    def for_cells(cls, *, config: ControllerConfig, priority: list[Compass]) -> CellDecider:
        """A new decider for one run: by default it needs only the priority list."""
        return cls(priority=priority)


def by_priority(sides: list[Compass], priority: list[Compass]) -> Compass:
    """The report's decision_making_policy: one side is taken, else the first by priority."""
    if len(sides) == 1:
        return sides[0]
    return next(side for side in priority if side in sides)

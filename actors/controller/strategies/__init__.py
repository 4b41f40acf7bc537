"""Cell-map strategies for mazes with loops: Trémaux and flood fill (docs/strategies.md).

A strategy is asked once per cell the robot reaches — the cell's four sides already sensed into
the map — which side to leave through. ``final`` says whether the exit gate ends the run now
(flood fill passes the goal on its search run and ends only on the speed run).
"""

from __future__ import annotations

from typing import Protocol

from bridge.messages import ControllerConfig
from actors.controller.cellmap import CellMap
from world.enums import Compass
from world.maze_file import Cell


class Strategy(Protocol):
    """What the cell controller asks of a strategy."""

    priority: list[Compass]
    """The configured priority list (ties are broken by it; a hot reload replaces it)."""

    @property
    def mode(self) -> str:
        """The phase, for the Decision messages (EXPLORING, ESCAPING, RETURNING, SPEED_RUN)."""
        ...

    @property
    def final(self) -> bool:
        """Whether passing the exit gate now ends the run."""
        ...

    def decide(self, cell: Cell, came_from: Compass | None, cmap: CellMap, heading: Compass) -> Compass:
        """The side of cell to leave through (an open one); ControllerFailure when none is left.

        came_from is the side the robot entered cell by (None at the start); heading the way it
        faces."""
        ...


def by_priority(sides: list[Compass], priority: list[Compass]) -> Compass:
    """The report's decision_making_policy: one side is taken, else the first by priority."""
    if len(sides) == 1:
        return sides[0]
    return next(side for side in priority if side in sides)


def make_strategy(config: ControllerConfig, priority: list[Compass]) -> Strategy:
    """The strategy config.strategy names; ValueError (one line) if it cannot run."""
    from actors.controller.strategies.floodfill import Floodfill
    from actors.controller.strategies.tremaux import Tremaux

    if config.strategy == "tremaux":
        return Tremaux(priority=priority)
    if config.strategy == "floodfill":
        if not config.goal_cells:
            raise ValueError("strategy floodfill needs goal_cells (the G cells of a micromouse maze file)")
        start = tuple(config.start_cell)
        goals = frozenset(tuple(cell) for cell in config.goal_cells)
        if start in goals:
            raise ValueError(f"start_cell {start} is one of the goal_cells")
        return Floodfill(priority=priority, start=start, goals=goals)  # type: ignore[arg-type]
    raise ValueError(f"strategy {config.strategy!r} is not a cell-map strategy (tremaux, floodfill)")

"""The cell map: the walls the robot has sensed, side by side, on the maze's cell grid.

Cells are (column, row) from the south-west, as in the maze files. Each side between two cells
is UNKNOWN until a sensor saw it, then OPEN or WALL; a side is stored once and read from both
of its cells. The map is unbounded (the controller does not know the maze's size): its extent is
what was sensed. It serialises to a plain dict (results, wire messages), renders in the
micromouse text layout, and checks itself against a real maze on the cells the robot visited.
"""

from __future__ import annotations

from enum import Enum
from typing import TYPE_CHECKING, Any, TypedDict

from world.dimensions import Cell
from world.enums import CLOCKWISE, Compass

if TYPE_CHECKING:
    from world.maze_file import Maze

SIDES = CLOCKWISE
"""The four sides of a cell, in the maze files' N, E, S, W order."""
STEP: dict[Compass, Cell] = {side: side.step for side in SIDES}
_BY_LETTER = {side.letter: side for side in SIDES}


class CellMapExport(TypedDict):
    """``CellMap.to_dict``: the fields of a CellMapSnapshot and of RunResult.cell_map."""

    visited: list[list[int]]
    walls: list[list[int | str]]
    openings: list[list[int | str]]


class Side(Enum):
    """What is known of one side of a cell."""

    UNKNOWN = "unknown"
    OPEN = "open"
    WALL = "wall"


def neighbour(cell: Cell, side: Compass) -> Cell:
    """The cell beyond that side."""
    dc, dr = STEP[side]
    return cell[0] + dc, cell[1] + dr


def side_toward(cell: Cell, other: Cell) -> Compass:
    """The side of cell that faces its neighbour other."""
    delta = (other[0] - cell[0], other[1] - cell[1])
    for side, step in STEP.items():
        if step == delta:
            return side
    raise ValueError(f"cells {cell} and {other} are not neighbours")


def _key(cell: Cell, side: Compass) -> tuple[Cell, Compass]:
    """One key per side: the west or south cell's EAST or NORTH side."""
    if side is Compass.SOUTH:
        return neighbour(cell, side), Compass.NORTH
    if side is Compass.WEST:
        return neighbour(cell, side), Compass.EAST
    return cell, side


class CellMap:
    """Sensed sides and visited cells; ``version`` grows with every change."""

    def __init__(self) -> None:
        self._sides: dict[tuple[Cell, Compass], Side] = {}
        self.visited: set[Cell] = set()
        self.version = 0
        self.walls_version = 0
        """Grows only when a wall appears or disappears (what a flood depends on)."""

    def get(self, cell: Cell, side: Compass) -> Side:
        return self._sides.get(_key(cell, side), Side.UNKNOWN)

    def set(self, cell: Cell, side: Compass, state: Side) -> bool:
        """Record what a sensor saw; True if the map changed."""
        key = _key(cell, side)
        before = self._sides.get(key, Side.UNKNOWN)
        if before is state:
            return False
        self._sides[key] = state
        self.version += 1
        if Side.WALL in (before, state):
            self.walls_version += 1
        return True

    def visit(self, cell: Cell) -> None:
        if cell not in self.visited:
            self.visited.add(cell)
            self.version += 1

    def is_open(self, cell: Cell, side: Compass) -> bool:
        return self.get(cell, side) is Side.OPEN

    def open_sides(self, cell: Cell) -> list[Compass]:
        """The sides known to be open, in N, E, S, W order."""
        return [side for side in SIDES if self.get(cell, side) is Side.OPEN]

    def known(self, cell: Cell) -> bool:
        """Whether all four sides of cell are known."""
        return all(self.get(cell, side) is not Side.UNKNOWN for side in SIDES)

    # --- export --------------------------------------------------------------------------

    def to_dict(self) -> CellMapExport:
        """{"visited": [[c, r]...], "walls": [[c, r, "N"|"E"]...], "openings": [...]}, sorted.

        Each side appears once, as the NORTH or EAST side of its south or west cell."""
        walls: list[list[int | str]] = []
        openings: list[list[int | str]] = []
        for (cell, side), state in sorted(self._sides.items(), key=lambda kv: (kv[0][0], kv[0][1].letter)):
            (walls if state is Side.WALL else openings).append([cell[0], cell[1], side.letter])
        return {"visited": [[c, r] for c, r in sorted(self.visited)], "walls": walls, "openings": openings}

    @classmethod
    def from_dict(cls, data: Any) -> CellMap:
        """The map of a ``to_dict`` export; ValueError (one line) on anything else."""
        cmap = cls()
        try:
            for c, r in data["visited"]:
                cmap.visit((int(c), int(r)))
            for name, state in (("walls", Side.WALL), ("openings", Side.OPEN)):
                for c, r, letter in data[name]:
                    cmap.set((int(c), int(r)), _BY_LETTER[letter], state)
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"cell map: not a CellMap.to_dict() export ({type(exc).__name__}: {exc})") from None
        return cmap

    def extent(self) -> tuple[int, int]:
        """(columns, rows) from (0, 0) that hold every visited cell and sensed side."""
        cells = [cell for cell in (*self.visited, *(cell for cell, _ in self._sides))
                 if cell[0] >= 0 and cell[1] >= 0]
        return (max((c for c, _ in cells), default=0) + 1, max((r for _, r in cells), default=0) + 1)

    def render(self, *, marks: dict[Cell, str] | None = None, size: tuple[int, int] = (0, 0)) -> str:
        """The map in the micromouse text layout (top line north): ``---``/``|`` walls, blanks for
        open sides, `` . ``/``:`` for sides never sensed; marks put a letter in a cell (S, G...).
        It covers the extent, or size (columns, rows) if larger, e.g. the maze's when known."""
        width, height = (max(a, b) for a, b in zip(self.extent(), size))
        marks = marks or {}
        glyph = {Side.WALL: ("---", "|"), Side.OPEN: ("   ", " "), Side.UNKNOWN: (" . ", ":")}
        out = []
        for r in range(height, -1, -1):
            out.append("o" + "o".join(glyph[self.get((c, r), Compass.SOUTH)][0] for c in range(width)) + "o")
            if r == 0:
                break
            row = r - 1
            line = "".join(glyph[self.get((c, row), Compass.WEST)][1] + f" {marks.get((c, row), ' ')} "
                           for c in range(width))
            out.append(line + glyph[self.get((width - 1, row), Compass.EAST)][1])
        return "\n".join(out) + "\n"

    def mismatches(self, maze: Maze) -> list[str]:
        """Where the map disagrees with the real maze on a visited cell: a side sensed wrong, a
        side never sensed, or a visited cell outside the maze. Empty when the map is right."""
        out = []
        for cell in sorted(self.visited):
            if not (0 <= cell[0] < maze.width and 0 <= cell[1] < maze.height):
                out.append(f"cell {cell} is outside the {maze.width}x{maze.height} maze")
                continue
            for side in SIDES:
                state = self.get(cell, side)
                real = Side.OPEN if maze.is_open(cell, side.letter) else Side.WALL
                if state is not real:
                    out.append(f"cell {cell} {side.name}: map {state.value}, maze {real.value}")
        return out

"""Maze files: read and write the micromouse ASCII format (SPEC §2).

The format of the public ``micromouseonline/mazefiles`` collection, so those files load unchanged:
a W x H maze is 2H+1 lines of 4W+1 characters; ``o`` posts, ``---`` horizontal walls, ``|``
vertical walls, the top line is north. The cell marker sits at column 4x+2 of an odd line:
``S`` start, ``^ > v <`` start with that heading, ``G`` goal cell, space otherwise.
Trailing spaces may be trimmed (lines are right-padded) and a gap on the west side makes a
line begin with a space. Every problem is a one-line :class:`MazeError` naming line and column.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, TypeAlias

import numpy as np

from world.dimensions import MAX_SIDE as MAX_SIDE, Cell as Cell  # re-exported for the maze's users
from world.enums import CLOCKWISE

if TYPE_CHECKING:
    import networkx as nx

SIDES = tuple(c.letter for c in CLOCKWISE)
"""The sides of a cell as the file names them: N, E, S, W (world.enums.Compass's initials)."""
HEADING_DEG = {c.letter: c.value for c in CLOCKWISE}
"""Side -> its heading in the report's convention (world.enums.Compass)."""
STEP: dict[str, Cell] = {c.letter: c.step for c in CLOCKWISE}
_Fail: TypeAlias = "Callable[[int, int | None, str], MazeError]"
"""fail(line, column, what): the error of a file at that place."""
MAX_FILE_BYTES = 1024 * 1024
"""The largest maze file read: a 64 x 64 maze is 33 KB (more with comments); a bigger file is refused unread."""

_ARROWS = {"^": "N", ">": "E", "v": "S", "<": "W"}
_ARROW_OF = {side: arrow for arrow, side in _ARROWS.items()}
_ALPHABET = frozenset("o-| SG^>v<")
_MARKERS = frozenset(" SG^>v<")


class MazeError(ValueError):
    """A maze file that breaks the format or the report's constraints; one line, with position."""

    def __init__(self, source: str, line: int, col: int | None, what: str) -> None:
        where = f"{source}:{line}" if col is None else f"{source}:{line}:{col}"
        super().__init__(f"{where}: {what}")
        self.source, self.line, self.col, self.what = source, line, col, what


@dataclass(frozen=True, kw_only=True, eq=False)
class Maze:
    """A rectangular maze of cells with walls, one start and an exit (G cells or a boundary gap).

    ``h_walls[j, c]`` is the wall on horizontal line j (0 = south boundary, height = north
    boundary) below row j of column c; ``v_walls[r, i]`` the wall on vertical line i (0 = west
    boundary) of row r. Both are read-only numpy bool arrays.
    """

    width: int
    height: int
    h_walls: np.ndarray
    v_walls: np.ndarray
    start: Cell
    start_heading_deg: float
    goal_cells: frozenset[Cell] = field(default_factory=frozenset)
    exit: tuple[Cell, str] | None = None
    """The boundary gap (cell, side) that is the exit gate; None when the exit is the G cells."""
    name: str = ""

    def __post_init__(self) -> None:
        for attr, shape in (
            ("h_walls", (self.height + 1, self.width)),
            ("v_walls", (self.height, self.width + 1)),
        ):
            walls = np.array(getattr(self, attr), dtype=bool)
            if walls.shape != shape:
                raise ValueError(f"Maze.{attr} has shape {walls.shape}, expected {shape}")
            walls.setflags(write=False)
            object.__setattr__(self, attr, walls)
        if not (0 <= self.start[0] < self.width and 0 <= self.start[1] < self.height):
            raise ValueError(f"Maze.start {self.start} is outside the {self.width}x{self.height} grid")
        if self.start_heading_deg not in HEADING_DEG.values():
            raise ValueError(f"Maze.start_heading_deg={self.start_heading_deg} is not N, E, S or W")

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Maze):
            return NotImplemented
        return (
            (self.width, self.height, self.start, self.start_heading_deg, self.goal_cells)
            == (other.width, other.height, other.start, other.start_heading_deg, other.goal_cells)
            and self.exit == other.exit
            and np.array_equal(self.h_walls, other.h_walls)
            and np.array_equal(self.v_walls, other.v_walls)
        )

    def __hash__(self) -> int:
        return hash((self.width, self.height, self.h_walls.tobytes(), self.v_walls.tobytes()))

    @property
    def exit_cells(self) -> frozenset[Cell]:
        """The cells that end the run: the G cells, or the cell of the exit gap."""
        if self.goal_cells:
            return self.goal_cells
        return frozenset({self.exit[0]}) if self.exit else frozenset()

    def cells(self) -> list[Cell]:
        """Every cell, row by row from the south-west corner."""
        return [(c, r) for r in range(self.height) for c in range(self.width)]

    def is_open(self, cell: Cell, side: str) -> bool:
        """Whether the side ('N', 'E', 'S', 'W') of cell has no wall (a boundary gap counts)."""
        c, r = cell
        if not (0 <= c < self.width and 0 <= r < self.height):
            raise ValueError(f"cell {cell} is outside the {self.width}x{self.height} maze")
        if side == "N":
            return not self.h_walls[r + 1, c]
        if side == "S":
            return not self.h_walls[r, c]
        if side == "E":
            return not self.v_walls[r, c + 1]
        if side == "W":
            return not self.v_walls[r, c]
        raise ValueError(f"side {side!r} is not one of N, E, S, W")

    def open_sides(self, cell: Cell) -> list[str]:
        """The open sides of cell, in the order N, E, S, W."""
        return [side for side in SIDES if self.is_open(cell, side)]

    def is_boundary_side(self, cell: Cell, side: str) -> bool:
        """Whether that side of cell is on the outer wall."""
        dc, dr = STEP[side]
        c, r = cell[0] + dc, cell[1] + dr
        return not (0 <= c < self.width and 0 <= r < self.height)

    def boundary_gaps(self) -> list[tuple[Cell, str]]:
        """Every gap in the outer wall as (cell, side), in file order (top to bottom, left to right)."""
        gaps = [
            (cell, side)
            for cell in self.cells()
            for side in SIDES
            if self.is_boundary_side(cell, side) and self.is_open(cell, side)
        ]
        return sorted(gaps, key=lambda gap: _side_pos(self.height, *gap))

    def passages(self) -> list[tuple[Cell, Cell]]:
        """Every pair of neighbouring cells with no wall between them, the south-west one first,
        in row order from the south-west corner."""
        edges: list[tuple[Cell, Cell]] = []
        for c, r in self.cells():
            if c + 1 < self.width and not self.v_walls[r, c + 1]:
                edges.append(((c, r), (c + 1, r)))
            if r + 1 < self.height and not self.h_walls[r + 1, c]:
                edges.append(((c, r), (c, r + 1)))
        return edges

    def neighbours(self) -> dict[Cell, list[Cell]]:
        """Each cell's open neighbours, in the order graph() joins them (a fresh dict each call)."""
        adjacent: dict[Cell, list[Cell]] = {cell: [] for cell in self.cells()}
        for a, b in self.passages():
            adjacent[a].append(b)
            adjacent[b].append(a)
        return adjacent

    def graph(self) -> nx.Graph[Cell]:
        """The cells as nodes, joined where no wall separates them (a fresh graph each call)."""
        import networkx as nx  # for analyses only: parsing and the actors do without it

        g: nx.Graph[Cell] = nx.Graph()
        g.add_nodes_from(self.cells())
        g.add_edges_from(self.passages())
        return g

    def reachable(self, start: Cell) -> set[Cell]:
        """The cells joined to start by open passages (start included)."""
        adjacent = self.neighbours()
        seen, todo = {start}, [start]
        while todo:
            for nxt in adjacent[todo.pop()]:
                if nxt not in seen:
                    seen.add(nxt)
                    todo.append(nxt)
        return seen


def heading_for_start(maze: Maze, cell: Cell) -> float:
    """The heading an ``S`` start gets: its single open side into the maze, else north."""
    inner = [s for s in maze.open_sides(cell) if not maze.is_boundary_side(cell, s)]
    return HEADING_DEG[inner[0]] if len(inner) == 1 else HEADING_DEG["N"]


# --- positions in the file (1-based line, column) ------------------------------------------


def _cell_pos(height: int, cell: Cell) -> tuple[int, int]:
    c, r = cell
    return 2 * (height - 1 - r) + 2, 4 * c + 3


def _side_pos(height: int, cell: Cell, side: str) -> tuple[int, int]:
    line, col = _cell_pos(height, cell)
    offset = {"N": (-1, 0), "S": (1, 0), "E": (0, 2), "W": (0, -2)}[side]
    return line + offset[0], col + offset[1]


def _between_pos(height: int, a: Cell, b: Cell) -> tuple[int, int]:
    a, b = sorted((a, b))
    return _side_pos(height, a, "E" if b[0] > a[0] else "N")


# --- parsing -------------------------------------------------------------------------------


def load_maze(path: str | Path, *, allow_loops: bool = False) -> Maze:
    """Read and validate a maze file; the maze's name is the file stem."""
    path = Path(path)
    try:
        with path.open("rb") as f:
            data = f.read(MAX_FILE_BYTES + 1)  # a device or a FIFO that never ends is not read to its end
        if len(data) > MAX_FILE_BYTES:
            raise MazeError(str(path), 1, None, f"larger than {MAX_FILE_BYTES} bytes, not a maze file (allowed at most 1 MiB)")
        text = data.decode("utf-8").replace("\r\n", "\n").replace("\r", "\n")  # as read_text() reads
    except OSError as exc:
        raise MazeError(str(path), 1, None, f"cannot read maze file: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise MazeError(str(path), 1, None, f"not a text file: {exc.reason}") from None
    return parse_maze(text, source=str(path), allow_loops=allow_loops)


def parse_maze(text: str, *, source: str = "<string>", allow_loops: bool = False) -> Maze:
    """Parse and validate maze text (SPEC §2); raise :class:`MazeError` on the first problem."""

    def fail(line: int, col: int | None, what: str) -> MazeError:
        return MazeError(source, line, col, what)

    lines = [ln.rstrip(" \t\r\n") for ln in text.splitlines()]
    while lines and not lines[-1]:
        lines.pop()
    n = len(lines)
    if n == 0:
        raise fail(1, None, "empty maze file")
    if n % 2 == 0:
        raise fail(n, None, f"truncated: {n} lines, a W x H maze has 2H+1 (an odd number)")
    north = len(lines[0])
    if (north - 1) % 4:
        raise fail(1, north, f"north line is {north} characters, a W x H maze has 4W+1")
    width, height = (north - 1) // 4, (n - 1) // 2
    if not 1 <= width <= MAX_SIDE:
        raise fail(1, min(north, 4 * MAX_SIDE + 2), f"width {width} out of range 1..{MAX_SIDE}")
    if not 1 <= height <= MAX_SIDE:
        raise fail(min(n, 2 * MAX_SIDE + 2), 1, f"height {height} out of range 1..{MAX_SIDE}")
    full = 4 * width + 1
    for i, ln in enumerate(lines):
        if len(ln) > full:
            what = f"line is {len(ln)} characters, longer than the north line ({full})"
            raise fail(i + 1, full + 1, what)
    rows = [ln.ljust(full) for ln in lines]
    for i, ln in enumerate(rows):
        _check_line(ln, i % 2 == 0, fail, row=i + 1)

    h = np.array([[rows[2 * (height - j)][4 * c + 1] == "-" for c in range(width)]
                  for j in range(height + 1)])
    v = np.array([[rows[2 * (height - 1 - r) + 1][4 * i] == "|" for i in range(width + 1)]
                  for r in range(height)])

    starts: list[tuple[Cell, str]] = []
    goals: set[Cell] = set()
    for r in range(height - 1, -1, -1):
        for c in range(width):
            mark = rows[2 * (height - 1 - r) + 1][4 * c + 2]
            if mark == "G":
                goals.add((c, r))
            elif mark != " ":
                if starts:
                    line, col = _cell_pos(height, starts[0][0])
                    what = f"second start (the first is at line {line}, column {col})"
                    raise fail(*_cell_pos(height, (c, r)), what)
                starts.append(((c, r), mark))
    if not starts:
        raise fail(1, None, "no start: mark the start cell with S or one of ^ > v <")
    start, mark = starts[0]
    probe = Maze(width=width, height=height, h_walls=h, v_walls=v, start=start, start_heading_deg=90.0)
    heading = HEADING_DEG[_ARROWS[mark]] if mark in _ARROWS else heading_for_start(probe, start)

    exit_gap: tuple[Cell, str] | None = None
    if not goals:
        gaps = [g for g in probe.boundary_gaps() if g[0] != start]
        if not gaps:
            raise fail(1, None, "no exit: no G cell and no gap in the outer wall but the start's")
        if len(gaps) > 1:
            line, col = _side_pos(height, *gaps[0])
            what = f"second exit gap (the first is at line {line}, column {col}); a maze has one exit"
            raise fail(*_side_pos(height, *gaps[1]), what)
        exit_gap = gaps[0]

    maze = Maze(
        width=width, height=height, h_walls=h, v_walls=v, start=start, start_heading_deg=heading,
        goal_cells=frozenset(goals), exit=exit_gap,
        name="" if source.startswith("<") else Path(source).stem,
    )
    _check_topology(maze, allow_loops, fail)
    return maze


def _check_line(line: str, posts: bool, fail: _Fail, *, row: int) -> None:
    """Check one padded line (number row) character by character; posts = an even (post and wall) line."""
    for col, ch in enumerate(line):
        if ch not in _ALPHABET:
            raise fail(row, col + 1, f"unknown character {ch!r}")
        k = col % 4
        if posts:
            if k == 0 and ch != "o":
                raise fail(row, col + 1, "missing post 'o'" if ch == " " else f"expected 'o', found {ch!r}")
            if k == 1:
                seg = line[col : col + 3]
                bad = next((j for j, x in enumerate(seg) if x not in _ALPHABET), None)
                if bad is not None:
                    raise fail(row, col + bad + 1, f"unknown character {seg[bad]!r}")
                if seg not in ("---", "   "):
                    raise fail(row, col + 1, f"broken wall {seg!r}: expected '---' or '   ' between posts")
        elif k == 0 and ch not in "| ":
            raise fail(row, col + 1, f"expected '|' or ' ' between cells, found {ch!r}")
        elif k == 2 and ch not in _MARKERS:
            raise fail(row, col + 1, f"expected a cell marker (S G ^ > v < or space), found {ch!r}")
        elif k in (1, 3) and ch != " ":
            raise fail(row, col + 1, f"expected ' ' inside a cell, found {ch!r}")


def _check_topology(maze: Maze, allow_loops: bool, fail: _Fail) -> None:
    """Exit reachable from the start; when a tree is required, no loop and every cell reachable."""
    reach = maze.reachable(maze.start)
    if not reach & maze.exit_cells:
        if maze.exit:
            where = _side_pos(maze.height, *maze.exit)
        else:
            where = min(_cell_pos(maze.height, cell) for cell in maze.goal_cells)
        raise fail(*where, "exit unreachable from the start")
    if allow_loops:
        return
    root: dict[Cell, Cell] = {cell: cell for cell in maze.cells()}

    def find(cell: Cell) -> Cell:
        while root[cell] != cell:
            root[cell] = root[root[cell]]
            cell = root[cell]
        return cell

    for a, b in sorted(maze.passages(), key=lambda e: _between_pos(maze.height, *e)):
        if find(a) == find(b):
            what = f"loop: cells {a} and {b} are already connected; a tree is required"
            raise fail(*_between_pos(maze.height, a, b), what)
        root[find(a)] = find(b)
    for cell in sorted(maze.cells(), key=lambda c: _cell_pos(maze.height, c)):
        if cell not in reach:
            raise fail(*_cell_pos(maze.height, cell), f"cell {cell} unreachable from the start")


# --- writing -------------------------------------------------------------------------------


def format_maze(maze: Maze) -> str:
    """The maze as file text (trailing newline); parse_maze(format_maze(m)) == m."""
    w, h = maze.width, maze.height
    out: list[str] = []
    for j in range(h, -1, -1):
        out.append("o" + "o".join("---" if maze.h_walls[j, c] else "   " for c in range(w)) + "o")
        if j == 0:
            break
        r = j - 1
        cells = []
        for c in range(w):
            cells.append("|" if maze.v_walls[r, c] else " ")
            cells.append(f" {_marker(maze, (c, r))} ")
        cells.append("|" if maze.v_walls[r, w] else " ")
        out.append("".join(cells))
    return "\n".join(out) + "\n"


def _marker(maze: Maze, cell: Cell) -> str:
    if cell == maze.start:
        if maze.start_heading_deg == heading_for_start(maze, cell):
            return "S"
        side = next(s for s, deg in HEADING_DEG.items() if deg == maze.start_heading_deg)
        return _ARROW_OF[side]
    return "G" if cell in maze.goal_cells else " "

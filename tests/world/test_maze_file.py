"""Maze files: Maze_1, the micromouse format, round trips and every error case with its position."""

from __future__ import annotations

from pathlib import Path

import networkx as nx
import pytest

from world.generator import generate_maze
from world.maze_file import MazeError, format_maze, load_maze, parse_maze

MAZE_1 = Path(__file__).resolve().parents[2] / "mazes" / "maze_1.txt"

MICROMOUSE_4X4 = """\
o---o---o---o---o
| G |           |
o   o   o   o---o
|       |       |
o---o---o---o   o
|               |
o   o---o---o   o
| S |           |
o---o---o---o---o
"""

SMALL = """\
o---o   o
| S     |
o---o---o
"""
"""2x1: start (0,0) facing east, exit gap north of (1,0)."""


def test_maze_1_start_exit_and_shape() -> None:
    maze = load_maze(MAZE_1)
    assert (maze.width, maze.height, maze.name) == (8, 8, "maze_1")
    assert maze.start == (7, 0)
    assert maze.start_heading_deg == 90.0
    assert maze.exit == ((0, 7), "N")
    assert maze.goal_cells == frozenset()
    assert maze.open_sides((7, 0)) == ["N"]
    assert nx.is_tree(maze.graph())
    assert format_maze(maze) == MAZE_1.read_text()


def test_micromouse_file_with_goal_cells_loads_unchanged() -> None:
    maze = parse_maze(MICROMOUSE_4X4, allow_loops=True)
    assert maze.start == (0, 0) and maze.start_heading_deg == 90.0
    assert maze.goal_cells == frozenset({(0, 3)})
    assert maze.exit is None
    assert format_maze(maze) == MICROMOUSE_4X4


def test_start_heading_from_arrow_and_from_single_opening() -> None:
    assert parse_maze(SMALL).start_heading_deg == 0.0
    arrow = parse_maze(SMALL.replace("S", "<"))
    assert arrow.start_heading_deg == 180.0
    assert format_maze(arrow) == SMALL.replace("S", "<")


def test_trimmed_trailing_spaces_crlf_and_west_gap() -> None:
    # a west gap makes line 2 begin with a space; it is the exit (not in the start cell)
    text = "o---o---o\n    |   |\no   o   o\n| S     |\no---o---o\n"
    maze = parse_maze(text)
    assert maze.exit == ((0, 1), "W")
    assert maze.start == (0, 0) and maze.start_heading_deg == 90.0  # two openings: north
    east_gap = "o---o---o\n| S      \no---o   o\n|       |\no---o---o\n"
    trimmed = "\r\n".join(line.rstrip() for line in east_gap.splitlines()) + "\r\n\r\n"
    assert trimmed != east_gap
    assert parse_maze(trimmed) == parse_maze(east_gap)
    assert parse_maze(trimmed).exit == ((1, 1), "E")


def test_gap_behind_start_is_an_entrance_not_an_exit() -> None:
    text = "o   o---o\n| S     |\no---o   o\n|       |\no---o   o\n"
    maze = parse_maze(text)
    assert maze.start == (0, 1) and maze.exit == ((1, 0), "S")
    assert maze.start_heading_deg == 0.0  # its only opening into the maze, not the entrance


def test_round_trip_on_50_generated_mazes() -> None:
    for k in range(50):
        maze = generate_maze(width=1 + k % 13, height=2 + (k * 5) % 17, seed=k)
        text = format_maze(maze)
        again = parse_maze(text)
        assert again == maze
        assert format_maze(again) == text


def _err(text: str, **kwargs: bool) -> MazeError:
    with pytest.raises(MazeError) as info:
        parse_maze(text, source="m.txt", **kwargs)
    message = str(info.value)
    assert "\n" not in message and message.startswith("m.txt:")
    return info.value


def _edit(line: int, col: int, new: str, text: str | None = None) -> str:
    """MAZE_1 (or text) with the characters at 1-based line, col replaced by new."""
    rows = (text or MAZE_1.read_text()).splitlines()
    row = rows[line - 1].ljust(col - 1 + len(new))
    rows[line - 1] = row[: col - 1] + new + row[col - 1 + len(new) :]
    return "\n".join(rows) + "\n"


@pytest.mark.parametrize(
    ("text", "line", "col", "what"),
    [
        ("\n".join(MAZE_1.read_text().splitlines()[:-1]), 16, None, "truncated"),
        (_edit(3, 34, "---o"), 3, 34, "longer than the north line"),
        (_edit(2, 7, "x"), 2, 7, "unknown character 'x'"),
        (_edit(3, 5, " "), 3, 5, "missing post"),
        (_edit(5, 10, "- -"), 5, 10, "broken wall"),
        (_edit(2, 3, "S"), 16, 31, "second start (the first is at line 2, column 3)"),
        (_edit(16, 31, " "), 1, None, "no start"),
        (_edit(1, 2, "---"), 1, None, "no exit"),
        (_edit(8, 33, " "), 8, 33, "second exit gap (the first is at line 1, column 3)"),
        ("o---o---o\n| S     |\no   o   o\n|       |\no---o   o\n", 4, 5, "loop: cells (0, 0) and (1, 0)"),
        (_edit(3, 6, "---", _edit(2, 5, "|")), 1, 3, "exit unreachable"),
        ("o\n", 1, 1, "width 0 out of range"),
        ("o" + "---o" * 65 + "\n|" + "   |" * 65 + "\no" + "---o" * 65 + "\n", 1, 258, "width 65 out of range"),
        ("", 1, None, "empty"),
    ],
)
def test_error_cases_name_line_and_column(text: str, line: int, col: int | None, what: str) -> None:
    err = _err(text)
    assert (err.line, err.col) == (line, col)
    assert what in err.what
    expected_where = f"m.txt:{line}" + (f":{col}" if col is not None else "")
    assert str(err).startswith(expected_where + ": ")


def test_height_out_of_range() -> None:
    text = "o---o\n" + "|   |\no---o\n" * 65
    err = _err(text)
    assert (err.line, err.col) == (130, 1) and "height 65" in err.what


def test_loops_accepted_when_allowed_and_unreachable_cells_rejected_for_a_tree() -> None:
    looped = _edit(9, 6, "   ")
    assert not nx.is_tree(parse_maze(looped, allow_loops=True).graph())
    walled = "o---o   o---o\n| S     |   |\no---o---o---o\n"
    err = _err(walled)
    assert (err.line, err.col) == (2, 11) and "cell (2, 0) unreachable" in err.what
    assert parse_maze(walled, allow_loops=True).exit == ((1, 0), "N")


def test_load_maze_missing_file_is_a_one_line_error(tmp_path: Path) -> None:
    with pytest.raises(MazeError, match=r"^.*nope\.txt:1: cannot read maze file"):
        load_maze(tmp_path / "nope.txt")

"""mp-maze: generate writes the generator's maze; show marks the path; broken files exit 2."""

from __future__ import annotations

from pathlib import Path

import pytest

from world.cli import main
from world.generator import generate_maze
from world.maze_file import format_maze

MAZE_1 = Path(__file__).resolve().parents[2] / "mazes" / "maze_1.txt"


def test_generate_writes_the_seeded_maze(tmp_path: Path) -> None:
    out = tmp_path / "m.txt"
    assert main(["generate", "--size", "8x6", "--seed", "3", "--out", str(out)]) == 0
    assert out.read_text() == format_maze(generate_maze(width=8, height=6, seed=3))


def test_show_marks_start_exit_and_path(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["show", str(MAZE_1)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[1] == "| E   . |           | .   .   . |"
    assert out[15] == "|                           | S |"
    assert sum(line.count(".") for line in out[:17]) == 37
    assert "size: 8x8" in out and "start: (7, 0) facing NORTH" in out and "exit: (0, 7) side N" in out
    assert "dead ends: 6" in out and "shortest path: 39 cells, 21.94 m" in out
    assert "loops: 0 (a perfect maze)" in out


RING = "o---o---o---o\n| S         |\no   o---o   o\n|           |\no---o---o   o\n"
"""A 3x2 maze whose cells make one ring round the wall in the middle, and an exit gap."""


def test_show_describes_a_maze_with_loops_and_counts_them(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    ring = tmp_path / "ring.txt"
    ring.write_text(RING)
    assert main(["show", str(ring)]) == 0
    assert "loops: 1 (independent cycles of the cell graph)" in capsys.readouterr().out.splitlines()
    looped = tmp_path / "looped.txt"
    assert main(["generate", "--size", "8x8", "--seed", "3", "--loops", "6", "--out", str(looped)]) == 0
    assert main(["show", str(looped)]) == 0
    out = capsys.readouterr().out.splitlines()
    # The six walls taken out, and the open 2x2 centre room: a seventh cycle.
    assert "loops: 7 (independent cycles of the cell graph)" in out and "size: 8x8" in out


def test_broken_file_prints_one_line_and_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.txt"
    bad.write_text("o---o\n| x |\no---o\n")
    assert main(["show", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err == f"{bad}:2:3: unknown character 'x'\n"


def test_bad_size_is_an_argparse_error() -> None:
    with pytest.raises(SystemExit) as info:
        main(["generate", "--size", "8by8", "--seed", "1"])
    assert info.value.code == 2

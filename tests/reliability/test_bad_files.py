"""Bad config.conf and maze files, options and folders through launch.py end to end: exit status 2
and one line.

tests/agent and tests/world cover the loaders key by key; here a representative set goes through
``python launch.py`` itself: nothing starts, nothing is made (no run folder), no traceback, and the
one line on stderr names the section, key, value and allowed range (config), the line and column
(maze), or the option and what it allows.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from bridge.session import free_loopback_endpoint
from tests.conftest import MAZE_1, ROOT

CONFIG = (ROOT / "config.conf").read_text()


def _launch(tmp_path: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "launch.py", "--listen", free_loopback_endpoint(), "--body", "kinematic",
                           "--out", str(tmp_path / "out"), *args],
                          cwd=ROOT, capture_output=True, text=True, timeout=30)


def _config(tmp_path: Path, section: str, key: str, value: str | None) -> Path:
    """config.conf with one key set to value (None: the key removed), the maze by absolute path."""
    out, current = [], ""
    for line in CONFIG.splitlines():
        header = re.fullmatch(r"\[(\w+)\]", line.strip())
        if header:
            current = header.group(1)
        name = line.split("=", 1)[0].strip() if "=" in line and not line.lstrip().startswith("#") else None
        if current == "MAZE" and name == "file":
            line = f"file = {MAZE_1}"
        if current == section and name == key:
            if value is None:
                continue
            line = f"{key} = {value}"
        out.append(line)
    path = tmp_path / "config.conf"
    path.write_text("\n".join(out) + "\n")
    return path


def _one_line(done: subprocess.CompletedProcess[str]) -> str:
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, lines
    assert not done.stdout.strip()
    return lines[0]


@pytest.mark.parametrize(("section", "key", "value", "allowed"), [
    ("ROBOT", "speed", "12", "5–10"),
    ("ROBOT", "speed", "fast", "5–10"),
    ("ROBOT", "speed", "nan", "5–10"),
    ("ROBOT", "rot_speed", "1.5", "2–4"),
    ("ROBOT", "safe_dist", "0.30", "0.18–0.20"),
    ("ROBOT", "safe_side_dist", "-0.12", "0.12–0.15"),
    ("ROBOT", "max_rot_attempts", "0", "1–100"),
    ("ROBOT", "max_rot_attempts", "2.5", "1–100"),
    ("ROBOT", "priority_list", "NORTH, NORTH, EAST, SOUTH", "NORTH, SOUTH, EAST, WEST"),
    ("ROBOT", "intelligence", "genius", "low, mid, high"),
    ("ROBOT", "auto_balancing", "maybe", "on, off"),
    ("ROBOT", "seed", "-1", "0–4294967295"),
    ("MAZE", "maze_number", "10000", "0–9999"),
    ("MAZE", "corridor_m", "0.60", "0.45–0.50"),
    ("MAZE", "wall_m", "0.05", "0.10–0.20"),
    ("MAZE", "file", "no/such/maze.txt", "no such file"),
    ("UTILITY", "severity", "loud", "none, low, mid, high"),
    ("UTILITY", "ext", "l/og", "letters, digits"),
    ("ZENOH", "mode", "mesh", "peer, client, router"),
    ("ZENOH", "connect", "127.0.0.1:7447", "<protocol>/<address>"),
    ("ZENOH", "namespace", "a/b", "letters, digits"),
])
def test_a_bad_config_value_names_section_key_value_and_range(tmp_path: Path, section: str, key: str,
                                                             value: str, allowed: str) -> None:
    line = _one_line(_launch(tmp_path, "--config", str(_config(tmp_path, section, key, value))))
    assert f"[{section}] {key} = {value}:" in line and allowed in line, line
    assert not (tmp_path / "out").exists(), "a run folder was made for a run that never started"


@pytest.mark.parametrize(("section", "key", "value", "allowed"), [
    ("ROBOT", "speed", "12", "5–10"),
    ("ROBOT", "priority_list", "NNNN", "NORTH, SOUTH, EAST, WEST"),
    ("MAZE", "wall_m", "0.3", "0.10–0.20"),
    ("UTILITY", "severity", "loud", "none, low, mid, high"),
])
def test_a_config_of_only_the_keys_it_changes_is_checked_the_same(tmp_path: Path, section: str, key: str,
                                                                  value: str, allowed: str) -> None:
    path = tmp_path / "mine.conf"
    path.write_text(f"[{section}]\n{key} = {value}\n")
    line = _one_line(_launch(tmp_path, "--config", str(path)))
    assert line.startswith(f"launch: {path}: [{section}] {key} = {value}:") and allowed in line, line
    assert not (tmp_path / "out").exists(), "a run folder was made for a run that never started"


def test_a_maze_file_found_nowhere_names_every_path_tried(tmp_path: Path) -> None:
    path = tmp_path / "mine.conf"
    path.write_text("[MAZE]\nfile = mazes/none.txt\n")
    line = _one_line(_launch(tmp_path, "--config", str(path)))
    tried = ", ".join(str(folder / "mazes" / "none.txt") for folder in (tmp_path, ROOT))  # ROOT is the current folder
    assert line == f"launch: {path}: [MAZE] file = mazes/none.txt: no such file (tried {tried})", line


def _maze(lines: list[str], edit: str) -> str:
    text = "\n".join(lines) + "\n"
    if edit == "truncated":
        return "\n".join(lines[:-1]) + "\n"
    if edit == "non-rectangular":
        return "\n".join(lines[:5] + [lines[5] + "   o"] + lines[6:]) + "\n"
    if edit == "unknown character":
        return text.replace("| S |", "| X |")
    if edit == "two starts":
        return "\n".join([lines[0], lines[1].replace("|       |", "| S     |", 1)] + lines[2:]) + "\n"
    if edit == "no exit":
        return text.replace("o   o---o", "o---o---o", 1)
    if edit == "a loop":
        return "\n".join(lines[:2] + [lines[2].replace("o---o   o", "o   o   o", 1)] + lines[3:]) + "\n"
    if edit == "unreachable exit":  # wall the exit cell (top left) off from the rest
        return "\n".join([lines[0], "|   |   " + lines[1][8:], "o---o" + lines[2][5:]] + lines[3:]) + "\n"
    if edit == "too wide":
        return "\n".join(["o" + "---o" * 65, "|" + "   |" * 64 + " S |", "o" + "---o" * 65]) + "\n"
    raise AssertionError(edit)


@pytest.mark.parametrize(("edit", "where", "what"), [
    ("truncated", r"16", "truncated"),
    ("non-rectangular", r"6:34", "longer than the north line"),
    ("unknown character", r"16:31", "unknown character 'X'"),
    ("two starts", r"16:31", "second start"),
    ("no exit", r"1", "no exit"),
    ("unreachable exit", r"1:3", "exit unreachable"),
    ("too wide", r"1:\d+", "width 65 out of range 1..64"),
])
def test_a_bad_maze_file_names_line_and_column(tmp_path: Path, edit: str, where: str, what: str) -> None:
    maze = tmp_path / "bad.txt"
    maze.write_text(_maze(MAZE_1.read_text().splitlines(), edit))
    line = _one_line(_launch(tmp_path, "--maze", str(maze)))
    assert re.match(rf"launch: {re.escape(str(maze))}:{where}: ", line), line
    assert what in line, line


def test_a_maze_with_a_loop_is_shown_with_its_loop_counted(tmp_path: Path) -> None:
    """A maze with a loop is valid: ``mp-maze show`` describes it, as launch runs it (the cell-map
    strategies explore mazes with loops)."""
    maze = tmp_path / "loop.txt"
    maze.write_text(_maze(MAZE_1.read_text().splitlines(), "a loop"))
    done = subprocess.run([sys.executable, "-m", "world.cli", "show", str(maze)], cwd=ROOT, capture_output=True,
                          text=True, timeout=30)
    assert done.returncode == 0 and not done.stderr, done.stderr
    assert "loops: 1 (independent cycles of the cell graph)" in done.stdout.splitlines()


def _big_file(tmp_path: Path) -> Path:
    """100 MB of comment lines: a config or maze file no one meant to give."""
    path = tmp_path / "big.txt"
    with path.open("wb") as f:
        line = b"# " + b"x" * 1021 + b"\n"
        for _ in range(100 * 1024):
            f.write(line)
    return path



# pytest.param(the arguments, made in tmp_path; what the one line must say, {t} standing for tmp_path)
BAD_INPUTS = [
    pytest.param(lambda t: ["--timeout", "-1"], "--timeout -1: allowed seconds > 0 and <= 3600", id="timeout -1"),
    pytest.param(lambda t: ["--timeout", "0"], "--timeout 0: allowed seconds > 0", id="timeout 0"),
    pytest.param(lambda t: ["--timeout", "nan"], "--timeout nan: allowed seconds > 0", id="timeout nan"),
    pytest.param(lambda t: ["--timeout", "inf"], "--timeout inf: allowed seconds > 0", id="timeout inf"),
    pytest.param(lambda t: ["--timeout", "soon"], "argument --timeout: invalid float value: 'soon'", id="timeout text"),
    pytest.param(lambda t: ["--noise", "-1"], "--noise -1: allowed a sigma of 0-1 m", id="noise -1"),
    pytest.param(lambda t: ["--noise", "nan"], "--noise nan: allowed a sigma of 0-1 m", id="noise nan"),
    pytest.param(lambda t: ["--seed", "-1"], "--seed -1: out of range 0–4294967295", id="seed -1"),
    pytest.param(lambda t: ["--seed", str(2**32)], f"--seed {2**32}: out of range 0–4294967295", id="seed 2**32"),
    pytest.param(lambda t: ["--out", "/proc/x"], "--out /proc/x: cannot write in /proc", id="out in /proc"),
    pytest.param(lambda t: ["--out", str(_touch(t / "file"))], "{t}/file: exists and is not a folder", id="out a file"),
    pytest.param(lambda t: ["--out", str(_touch(t / "file") / "run")], "{t}/file is not a folder", id="out under a file"),
    pytest.param(lambda t: ["--out", str(_read_only(t / "ro") / "run")], "cannot write in {ro}", id="out not writable"),
    pytest.param(lambda t: ["--config", str(_config(t, "UTILITY", "log_folder", "/proc/x"))],
                 "[UTILITY] log_folder = /proc/x: cannot write in /proc", id="log folder in /proc"),
    pytest.param(lambda t: ["--config", str(_config(t, "UTILITY", "log_folder", str(_touch(t / "log"))))],
                 "[UTILITY] log_folder = {t}/log: exists and is not a folder", id="log folder a file"),
    pytest.param(lambda t: ["--config", str(_big_file(t))], "big.txt: larger than 1048576 bytes, not a config file",
                 id="config 100 MB"),
    pytest.param(lambda t: ["--config", "/dev/zero"], "/dev/zero: larger than 1048576 bytes, not a config file",
                 id="config /dev/zero"),
    pytest.param(lambda t: ["--maze", str(_big_file(t))], "big.txt:1: larger than 1048576 bytes, not a maze file",
                 id="maze 100 MB"),
]


def _touch(path: Path) -> Path:
    path.write_text("")
    return path


READ_ONLY_AS_ROOT = Path("/sys/kernel")
"""A folder even root cannot make a file in (sysfs), where a mode-0555 folder would not stop root."""


def _read_only(path: Path) -> Path:
    """A folder this process cannot write in: mode 0555, or for root a sysfs folder."""
    if os.geteuid() == 0:
        return READ_ONLY_AS_ROOT
    path.mkdir()
    path.chmod(0o555)
    return path


@pytest.mark.parametrize(("args", "says"), BAD_INPUTS)
def test_bad_options_and_folders_are_refused_before_any_actor_starts(
        tmp_path: Path, args: Callable[[Path], list[str]], says: str) -> None:
    runs = ROOT / "runs"
    runs_before = set(runs.iterdir()) if runs.exists() else set()
    argv = args(tmp_path)
    if "--out" not in argv:
        argv += ["--out", str(tmp_path / "out")]
    if "--maze" not in argv:  # a name of its own: a run folder under runs/ would be named after it
        maze = tmp_path / f"refused_{os.getpid()}_{tmp_path.name}.txt"
        maze.write_text(MAZE_1.read_text())
        argv += ["--maze", str(maze)]
    stem = Path(argv[argv.index("--maze") + 1]).stem
    done = subprocess.run([sys.executable, "launch.py", "--listen", free_loopback_endpoint(), "--body", "kinematic",
                           "--store", str(tmp_path / "store.jsonl"), *argv],
                          cwd=ROOT, capture_output=True, text=True, timeout=30)
    line = _one_line(done)
    ro = READ_ONLY_AS_ROOT if os.geteuid() == 0 else tmp_path / "ro"
    assert line.startswith("launch: ") and says.format(t=tmp_path, ro=ro) in line, line
    # Nothing was made: no run folder, no log folder, no store; so no actor ever started.
    out = Path(argv[argv.index("--out") + 1])
    assert not (out.exists() and out.is_dir() and any(out.iterdir())) and not (tmp_path / "out").exists()
    assert not (tmp_path / "store.jsonl").exists() and not list(tmp_path.glob("**/*.log"))
    # Other tests may launch into runs/ meanwhile: only a folder named after this run's maze is this launch's.
    made = [p.name for p in (set(runs.iterdir()) if runs.exists() else set()) - runs_before if f"_{stem}_" in p.name]
    assert not made, f"a run folder appeared under runs/: {made}"

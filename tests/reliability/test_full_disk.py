"""A full disk under --out: every write path says so in one line a file and the run ends cleanly.

The disk is a tmpfs of a few pages mounted for the test (root only; skipped otherwise). With room
for nothing, the logger reports each log file it cannot write once, drops and counts their
records, and asks for the run to stop; the agent reports each result file once; launch says
which file it could not write and exits 1 - before, the logger looped on OSError (thousands of
tracebacks) and launch died with a traceback. With room for the logs and run.json but not the
drawings, the run solves, run.json says so, and the agent names the drawings it could not write.
"""

from __future__ import annotations

import errno
import json
import os
import re
import subprocess
import sys
import uuid
from collections import Counter
from collections.abc import Callable, Iterator
from pathlib import Path

import msgspec
import pytest

from actors.agent.store import RunStore, StoredRun
from bridge.session import free_loopback_endpoint
from tests.conftest import MAZE_1, ROOT

Mount = Callable[[str], Path]


@pytest.fixture
def small_disk(tmp_path: Path) -> Iterator[Mount]:
    """mount(size) -> a fresh tmpfs of that size (e.g. "16k"), unmounted after the test."""
    mounted: list[Path] = []

    def mount(size: str) -> Path:
        point = tmp_path / f"disk{len(mounted)}"
        point.mkdir()
        done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(point)],
                              capture_output=True, text=True)
        if done.returncode != 0:
            pytest.skip(f"a full disk needs a tmpfs mount, which is not permitted here: {done.stderr.strip()}")
        mounted.append(point)
        return point

    yield mount
    for point in mounted:
        subprocess.run(["umount", str(point)], capture_output=True)


def _launch(out: Path, tmp_path: Path, *extra: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "launch.py", "--listen", free_loopback_endpoint(), "--body", "kinematic",
                           "--maze", str(MAZE_1), "--robot", f"disk{uuid.uuid4().hex[:8]}", "--out", str(out),
                           "--store", str(tmp_path / "store.jsonl"), *extra],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)


def _cannot_write(stderr: str) -> Counter[tuple[str, str]]:
    """How many times each process (logger, agent, launch) reported each file as not writable."""
    return Counter(re.findall(r"^(\w+): cannot write (\S+): No space left on device", stderr, flags=re.M))


def test_a_disk_with_no_room_is_one_line_a_file_and_launch_exits_1(small_disk: Mount, tmp_path: Path) -> None:
    out = small_disk("16k") / "run"
    done = _launch(out, tmp_path, "--severity", "high")
    assert done.returncode == 1, done.stderr
    assert "Traceback" not in done.stderr, done.stderr[-3000:]
    reported = _cannot_write(done.stderr)
    assert reported and max(reported.values()) == 1, reported
    lines = [line for line in done.stderr.splitlines() if not line.startswith("robot time")]  # the status line
    assert len(lines) < 30, lines
    assert any(who == "logger" and path.startswith(f"{out}/logs/") for who, path in reported), reported
    assert ("agent", f"{out}/run.json") in reported and ("launch", f"{out}/run.json") in reported, reported
    assert re.search(r"logger: log records dropped, their files could not be written: \w+ \d+", done.stderr)
    assert done.stderr.count("log records dropped") == 1
    assert lines[-1].startswith(f"launch: cannot write {out}/run.json: No space left on device"), lines[-1]
    assert not (out / "run.json").exists()
    assert not list(out.glob("**/.*.tmp")), "a temporary file was left behind"


def test_room_for_the_record_but_not_the_drawings_solves_and_names_them(small_disk: Mount, tmp_path: Path) -> None:
    disk = small_disk("64k")
    out = disk / "run"
    done = _launch(out, tmp_path, "--severity", "low")
    assert "Traceback" not in done.stderr, done.stderr[-3000:]
    record = json.loads((out / "run.json").read_text())
    assert record["solved"] is True
    reported = _cannot_write(done.stderr)
    assert ("agent", f"{out}/tree.png") in reported and max(reported.values()) == 1, reported
    assert done.returncode == 1, done.stderr
    assert re.search(r"agent: agent failed: results not written \(tree\.png.*\): No space left on device", done.stderr)
    assert not (out / "tree.png").exists(), "a truncated drawing was left behind"
    assert "SOLVED" in done.stdout


def test_a_store_line_cut_short_by_a_full_disk_is_taken_back(small_disk: Mount) -> None:
    disk = small_disk("8k")  # two pages: one for the store, one filled
    store = RunStore(path=disk / "store.jsonl")
    run = StoredRun(maze_hash="ab" * 32, maze="maze_1", cells=30, priority_list=["NORTH", "WEST", "EAST", "SOUTH"],
                    intelligence="low", guided=False, sim_time_s=187.9, distance_m=26.5, number_of_dead_end=4,
                    route=["NORTH", "EAST"] * 10)
    line = msgspec.json.encode(run) + b"\n"
    lines = (4096 - 50) // len(line)
    (disk / "store.jsonl").write_bytes(line * lines)  # a last line would cross into the second page
    try:
        (disk / "filler").write_bytes(b"x" * 8192)
    except OSError as exc:
        assert exc.errno == errno.ENOSPC
    before = (disk / "store.jsonl").read_bytes()
    with pytest.raises(OSError) as info:
        store.append(run)
    assert info.value.errno == errno.ENOSPC
    assert (disk / "store.jsonl").read_bytes() == before
    assert store.runs() == [run] * lines
    os.unlink(disk / "filler")
    store.append(run)
    assert store.runs() == [run] * (lines + 1)

"""Soak: 30 consecutive Maze_1 launches grow neither memory nor open file descriptors.

Each launch is a fresh set of processes, sampled every 20 ms by bench.soak (the benchmark prints
the same figures): a leak in start-up or shutdown, or in what launch leaves on disk and reads
back (the run store), shows as a drift of the peaks from the first runs to the last; what a run
could leave on the machine (processes, Zenoh's shared-memory segments) is counted after them.
"""

from __future__ import annotations

from pathlib import Path

from bench.soak import NAMES, SEGMENTS_KEPT, growth, one_run, segments_left
from tests.conftest import MAZE_1

RUNS = 30
LIMIT = 0.10
"""Largest growth allowed, median of the last five runs over the median of the first five."""


def test_thirty_consecutive_maze_1_runs_grow_neither_memory_nor_descriptors(tmp_path: Path) -> None:
    runs = [one_run(maze=MAZE_1, body="kinematic", out=tmp_path / f"run{k}", store=tmp_path / "store.jsonl")
            for k in range(RUNS)]
    assert [(r.status, r.error) for r in runs] == [(0, "")] * RUNS
    assert sum(r.left_behind for r in runs) == 0
    # Shared memory is off in our sessions: no run's process maps a segment, none is left.
    assert [sorted(r.segments) for r in runs] == [[]] * RUNS
    assert len(segments_left(runs)) <= SEGMENTS_KEPT == 0
    for name in NAMES:
        assert all(name in r.rss_mb for r in runs), f"{name} was not seen in every run"
        for metric in ("rss_mb", "fds"):
            trend, _ = growth(runs, metric, name)
            assert trend <= LIMIT, f"{name} {metric} grew {trend:+.1%} from the first runs to the last"

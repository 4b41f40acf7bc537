"""Soak: 30 consecutive Maze_1 runs on one Robot grow neither memory nor open file descriptors.

The same logger, body, controller and agent processes, and the Robot's hub and supervisor in the
test's own process, live through all 30 runs (bench.soak, which prints the same figures): a leak
in any of them, per run, piles up and shows as a drift of each run's peak memory and of the
descriptors open at its end, from the runs after the warm-up to the last. Every run draws, as a
user's does, and builds the published tree; once the Robot is closed, no actor is left and no
Zenoh shared-memory segment is. That no actor outlives a launch is checked where launches end:
tests/test_launch.py (solved), tests/reliability/test_endings.py (interrupted) and
test_actor_death.py (an actor killed).
"""

from __future__ import annotations

import json
from pathlib import Path

from bench.soak import METRICS, NAMES, growth, same_route, soak
from tests.conftest import MAZE_1, REFERENCE

RUNS = 30
LIMIT = 0.10
"""Largest growth allowed, median of the last five runs over the median of the five after the
warm-up (bench.soak.WARM_UP)."""


def test_thirty_consecutive_maze_1_runs_grow_neither_memory_nor_descriptors(tmp_path: Path) -> None:
    found = soak(runs=RUNS, maze=MAZE_1, body="kinematic", folder=tmp_path)
    runs = found.runs
    reference = json.loads(REFERENCE.read_text())["Maze_1_NWES_0"]  # config.conf's priority and speed
    first = runs[0].result
    assert first.solved and first.tree_dict == reference["tree_dict"] and first.trajectory == reference["trajectory"]
    assert [k for k, r in enumerate(runs, 1) if not (r.result.solved and same_route(r.result, first))] == []
    assert all((r.result.out / "tree.png").exists() and (r.result.out / "trajectory.png").exists() for r in runs)
    assert found.left_behind == []
    # Shared memory is off in our sessions: no process maps a segment, none is left.
    assert found.segments == set() and found.segments_left == []
    for name in NAMES:
        for metric in METRICS:
            trend, _ = growth(runs, metric, name)
            values = [getattr(r, metric)[name] for r in runs]
            assert trend <= LIMIT, f"{name} {metric} grew {trend:+.1%} from the first runs to the last: {values}"

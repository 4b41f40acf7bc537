"""End to end in process: the controller on the kinematic body reproduces the published Maze_1
runs of the report (SPEC §7), without a single wall contact or BALANCE."""

from __future__ import annotations

import time

import pytest

from bridge.messages import ControllerConfig
from controller_helpers import MAZE_1, run_kinematic


@pytest.mark.parametrize(("run", "speed"), [("Maze_1_SWEN_0", 10.0), ("Maze_1_NWES_0", 8.0)])
def test_published_maze_1_runs_are_reproduced(reference_runs, run: str, speed: float) -> None:
    ref = reference_runs[run]
    config = ControllerConfig(speed=speed, rot_speed=2.0, safe_dist=0.2, safe_side_dist=0.12,
                              auto_balancing=True, intelligence="low",
                              priority_list=ref["priority_list"])
    wall_s = time.perf_counter()
    result, contacts = run_kinematic(MAZE_1, config)
    wall_s = time.perf_counter() - wall_s
    assert (result.solved, result.failure) == (True, None)
    assert result.tree_dict == ref["tree_dict"]
    assert list(result.tree_dict) == list(ref["tree_dict"])  # the same depth-first order
    assert result.number_of_nodes == ref["number_of_nodes"]
    assert result.number_of_dead_end == ref["number_of_dead_end"]
    assert result.trajectory == ref["trajectory"]
    assert contacts == 0
    assert result.balance_events == 0
    assert result.rotations == sum(1 for c, _ in ref["performed_com_actions"] if c == "ROTATE")
    assert wall_s < result.t_s / 20  # pauses cost robot time, not wall-clock time

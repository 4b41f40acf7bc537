"""On generated perfect mazes, the controller on the kinematic body makes exactly the moves and
the tree a cell-level oracle predicts, for many priority orders, speeds and rotation speeds."""

from __future__ import annotations

import itertools

import pytest

from bridge.messages import ControllerConfig
from controller_helpers import MAZE_1, oracle_run, run_kinematic
from world.generator import generate_maze
from world.maze_file import load_maze

ORDERS = list(itertools.permutations(["NORTH", "SOUTH", "EAST", "WEST"]))


def test_the_oracle_agrees_with_the_published_runs(reference_runs) -> None:
    maze = load_maze(MAZE_1)
    for ref in reference_runs.values():
        tree, nodes, dead, trajectory = oracle_run(maze, ref["priority_list"])
        assert (tree, nodes, dead, trajectory) == (
            ref["tree_dict"], ref["number_of_nodes"], ref["number_of_dead_end"], ref["trajectory"])


@pytest.mark.parametrize("seed", range(10))
def test_generated_maze_matches_the_oracle(seed: int) -> None:
    maze = generate_maze(width=4 + seed % 7, height=4 + (seed * 3) % 7, seed=seed)
    priority = list(ORDERS[(seed * 7) % 24])
    config = ControllerConfig(speed=(5.0, 6.0, 8.0, 10.0, 7.0)[seed % 5],
                              rot_speed=(2.0, 3.0, 4.0)[seed % 3], priority_list=priority)
    result, contacts = run_kinematic(maze, config)
    assert (result.solved, result.failure) == (True, None)
    tree, nodes, dead, trajectory = oracle_run(maze, priority)
    assert result.tree_dict == tree
    assert (result.number_of_nodes, result.number_of_dead_end) == (nodes, dead)
    assert result.trajectory == trajectory
    assert contacts == 0 and result.balance_events == 0

"""MetalPhoenix/Maze-v0: Gymnasium's own checks, and the report's policy solving Maze_1 with the
discrete primitives, with the published trees."""

from __future__ import annotations

import json

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import metalphoenix  # noqa: F401  (registers the environment)
from actors.agent.config import apply_overrides, for_maze, load_config
from actors.body.kinematic_sim import KinematicSim
from actors.body.lockstep import run_lockstep
from actors.controller.core import Controller
from metalphoenix.gym_env import GOAL_REWARD, MazeEnv
from metalphoenix.policy import ReportPolicy
from metalphoenix.primitives import ACTIONS, OBS_FRONT, OPEN
from tests.conftest import MAZE_1, REFERENCE, ROOT
from world.geometry import build_world
from world.maze_file import load_maze


@pytest.mark.parametrize(("actions", "body"), [("wheels", "kinematic"), ("primitives", "kinematic"),
                                             ("wheels", "pybullet")])
def test_gymnasium_env_checker_passes(actions: str, body: str) -> None:
    env = gymnasium.make("MetalPhoenix/Maze-v0", actions=actions, body=body, size=(4, 4))
    check_env(env.unwrapped)
    if actions == "primitives":
        assert env.action_space == gymnasium.spaces.Discrete(len(ACTIONS))
    else:
        assert env.action_space.shape == (2,) and env.observation_space.shape == (5,)
    env.close()


def test_reset_seed_picks_a_generated_maze_reproducibly() -> None:
    env = MazeEnv(size=(5, 5))
    names = [env.reset(seed=seed)[1]["maze"] for seed in (1, 1, 2)]
    assert names[0] == names[1] != names[2] and names[0].startswith("gen_5x5_s")
    first = env.reset(seed=3)[0]
    assert np.array_equal(first, env.reset(seed=3)[0])


def test_wheels_drive_one_control_period_each_after_the_lockstep_latency() -> None:
    env = MazeEnv(maze=MAZE_1)
    obs, info = env.reset(seed=0)
    assert info["t_s"] == 0.0 and obs[OBS_FRONT] == OPEN
    _, reward, terminated, truncated, info = env.step(np.array([8.0, 8.0]))
    assert info["t_s"] == pytest.approx(0.05) and not terminated and not truncated
    assert reward == pytest.approx(-0.0005)  # robot time only: no contact, no gate
    _, _, _, _, moved = env.step(np.array([8.0, 8.0]))
    assert moved["distance_m"] > info["distance_m"] == 0.0  # the first answer acts from the second period


def controller_run(priority: str) -> tuple[dict[str, dict[str, str]], list[str]]:
    """The same exploration by the controller itself, in process."""
    cfg = apply_overrides(load_config(ROOT / "config.conf"), priority=priority)
    world = build_world(load_maze(MAZE_1))
    result = run_lockstep(KinematicSim(world=world), Controller(config=for_maze(cfg.robot, world)))
    assert result is not None and result.solved
    return result.tree_dict, result.trajectory


@pytest.mark.parametrize("priority", ["SWEN", "NWES", "ESWN"])
def test_report_policy_on_the_primitives_solves_maze_1(priority: str) -> None:
    robot = apply_overrides(load_config(ROOT / "config.conf"), priority=priority).robot
    env = gymnasium.make("MetalPhoenix/Maze-v0", maze=MAZE_1, actions="primitives", config=robot)
    policy = ReportPolicy(config=robot)
    obs, info = env.reset(seed=0)
    total = 0.0
    for _ in range(10_000):
        obs, reward, terminated, truncated, info = env.step(policy.act(obs))
        total += float(reward)
        if terminated or truncated:
            break
    assert terminated and info["solved"] and info["failure"] is None and info["contacts"] == 0
    tree_dict = policy.finish()
    assert total == pytest.approx(GOAL_REWARD - 0.01 * info["t_s"])
    published = json.loads(REFERENCE.read_text()).get(f"Maze_1_{priority}_0")
    expected_tree, expected_trajectory = controller_run(priority)
    assert tree_dict == expected_tree and info["trajectory"] == expected_trajectory
    if published is not None:
        assert tree_dict == published["tree_dict"] and info["trajectory"] == published["trajectory"]
        assert policy.tree.number_of_nodes == published["number_of_nodes"]


def test_a_bad_maze_or_body_is_one_line() -> None:
    with pytest.raises(ValueError, match="unknown body kind 'car'"):
        MazeEnv(body="car")
    with pytest.raises(ValueError, match="simulated body"):
        MazeEnv(body="freenove")
    with pytest.raises(ValueError, match="action 99"):
        env = MazeEnv(actions="primitives")
        env.reset(seed=0)
        env.step(99)

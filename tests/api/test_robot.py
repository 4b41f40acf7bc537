"""metalphoenix.explore and Robot: real actor processes, real Zenoh on loopback.

A Robot runs maze after maze on actors started once, each run the run a separate launch makes of
the same options: the same tree, node counts, trajectory, commands and distance."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

import metalphoenix
from metalphoenix import BadInput, ExploreResult
from bridge import messages as m
from bridge.security import Security
from bridge.session import Endpoints, open_session
from metalphoenix.robot import Robot, RobotStopped
from tests.conftest import MAZE_1, REFERENCE, STORE
from world.generator import generate_maze
from world.maze_file import format_maze

SAME = ("solved", "failure", "tree_dict", "number_of_nodes", "number_of_dead_end", "trajectory",
        "performed_com_actions", "distance_m", "sim_time_s", "collisions", "rotations", "priority_list")
"""What a run on a warm robot shares with the same run launched alone (not its wall time)."""


def same_run(a: ExploreResult, b: ExploreResult) -> dict[str, tuple[object, object]]:
    """The fields in which two runs differ."""
    return {name: (getattr(a, name), getattr(b, name)) for name in SAME if getattr(a, name) != getattr(b, name)}


def mazes(folder: Path, sizes: list[tuple[int, int, int]]) -> list[Path]:
    paths = []
    for width, height, seed in sizes:
        maze = generate_maze(width=width, height=height, seed=seed)
        path = folder / f"{maze.name}.txt"
        path.write_text(format_maze(maze))
        paths.append(path)
    return paths


def test_explore_returns_the_run_json_typed(tmp_path: Path) -> None:
    result = metalphoenix.explore(maze=MAZE_1, body="kinematic", priority="SWEN", out=tmp_path, store=STORE)
    reference = json.loads(REFERENCE.read_text())["Maze_1_SWEN_0"]
    assert isinstance(result, ExploreResult) and result.out == tmp_path.resolve() and result.exit_status == 0
    assert result.solved and result.tree_dict == reference["tree_dict"] and result.trajectory == reference["trajectory"]
    assert result.number_of_nodes == reference["number_of_nodes"]
    record = json.loads((tmp_path / "run.json").read_text())
    assert {name: getattr(result, name) for name in record} == {
        **record, "performed_com_actions": [tuple(pair) for pair in record["performed_com_actions"]]}
    with pytest.raises(AttributeError):
        result.solved = False  # type: ignore[misc]


def test_explore_refuses_bad_input_in_one_line(tmp_path: Path) -> None:
    cases: tuple[tuple[dict[str, Any], str], ...] = (({"maze": tmp_path / "none.txt"}, "no such file"), ({"speed": 12}, "--speed 12"),
                           ({"body": "car"}, "--body car"), ({"colour": "red"}, "unknown option 'colour'"))
    for options, fault in cases:
        with pytest.raises(BadInput, match=fault) as caught:
            metalphoenix.explore(store=STORE, **options)
        assert "\n" not in str(caught.value)


def test_five_mazes_on_one_robot_equal_their_separate_launches(tmp_path: Path) -> None:
    files = mazes(tmp_path, [(4, 4, 1), (5, 5, 2), (4, 6, 3), (6, 4, 4)]) + [MAZE_1]
    runs: list[dict[str, Any]] = [{"maze": path, "priority": priority} for path, priority in zip(files, ("NWES", "SWEN", "ESWN", "WNES", "SWEN"))]
    alone = [metalphoenix.explore(body="kinematic", store=STORE, out=tmp_path / f"alone{k}", **run)
             for k, run in enumerate(runs)]
    with Robot(body="kinematic", out=tmp_path / "robot") as robot:
        pids = robot.pids
        assert set(pids) == {"logger", "body", "controller", "agent"}
        warm = []
        for k, run in enumerate(runs):
            warm.append(robot.explore(store=STORE, out=tmp_path / f"warm{k}", **run))
            # A result is handed over with its logs whole: the agent's last line is on disk, and
            # no line of the run goes into the next run's logs.
            agent_log = (warm[-1].out / "logs" / "agent.log").read_text()
            assert agent_log.count("results written") == 1 and agent_log.count("starting run") == 1, agent_log
        assert robot.pids == pids  # the same processes for every run
    for k, (a, w) in enumerate(zip(alone, warm)):
        assert a.solved and same_run(a, w) == {}, f"run {k} ({runs[k]['maze'].name})"
        assert w.out == (tmp_path / f"warm{k}").resolve() and w.exit_status == 0
        assert (w.out / "data_analysis.conf").exists() and (w.out / "tree.png").exists()
        body_log = (w.out / "logs" / "body.log").read_text()
        assert f"run {k + 1}: world {runs[k]['maze'].name} loaded" in body_log
        agent_log = (w.out / "logs" / "agent.log").read_text()
        assert agent_log.count("results written") == 1 and f"starting run warm{k}-" in agent_log
    assert not robot.running
    with pytest.raises(RobotStopped):
        robot.explore(maze=MAZE_1)


def test_pybullet_runs_on_one_robot_equal_their_launches(tmp_path: Path) -> None:
    files = mazes(tmp_path, [(4, 4, 5), (4, 4, 6)])
    alone = [metalphoenix.explore(maze=path, body="pybullet", store=STORE, out=tmp_path / f"a{k}")
             for k, path in enumerate(files)]
    with Robot(body="pybullet", out=tmp_path / "robot") as robot:
        warm = [robot.explore(maze=path, store=STORE, draw=False, out=tmp_path / f"w{k}")
                for k, path in enumerate(files)]
        with pytest.raises(BadInput, match="not an option of a run"):
            robot.explore(maze=files[0], gui=True)
    for a, w in zip(alone, warm):
        assert a.solved and same_run(a, w) == {}
        assert not (w.out / "tree.png").exists()  # draw=False: no drawing


def test_only_the_robots_launch_may_send_a_new_run(tmp_path: Path) -> None:
    """A session with the robot's read-only tools credentials puts NewRun messages of its own:
    the access control drops them, and the robot's own run is the published one."""
    forged_maze = mazes(tmp_path, [(4, 4, 1)])[0]
    with Robot(body="kinematic", out=tmp_path / "robot") as robot:
        secrets = robot._plan.secrets if robot._plan is not None else None
        assert secrets is not None and robot.hub is not None
        tools = open_session(Endpoints(connect=(robot.hub,), security=Security(
            credentials=secrets.credentials("tools"), users=secrets.users, access=secrets.access)))
        keys = robot._plan.keys if robot._plan is not None else None
        assert keys is not None
        heard: list[int] = []
        tools.declare_subscriber(keys.topic("frame"), lambda _sample: heard.append(1))
        try:
            for number in (1, 2, 99):
                forged = m.NewRun(run=number, out=str(tmp_path / "forged"), config=str(MAZE_1.parents[1] / "config.conf"),
                                  maze_file=str(forged_maze), corridor_m=0.47, wall_m=0.10, store=str(STORE),
                                  log_folder=str(tmp_path / "forged" / "logs"))
                tools.put(keys.topic("run"), m.encode(forged))
            result = robot.explore(maze=MAZE_1, priority="SWEN", store=STORE, out=tmp_path / "real")
            assert heard, "the tools session is not linked to the robot: it read no frame"
        finally:
            tools.close()  # type: ignore[no-untyped-call]
    reference = json.loads(REFERENCE.read_text())["Maze_1_SWEN_0"]
    assert result.solved and result.tree_dict == reference["tree_dict"]
    assert not (tmp_path / "forged").exists()
    assert "run 1: world maze_1.txt loaded" in (result.out / "logs" / "body.log").read_text()

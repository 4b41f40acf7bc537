"""Fleet isolation: 3 robots on one Zenoh network, each its own launch (logger, body,
controller, agent), each explores its own maze with exactly the tree it has alone.

Robot 0's launch hub listens on endpoint A; robots 1 and 2 listen on their own endpoints and
``--connect`` A, so every actor of every robot is on one network. A spy session connected to
A only hears the three robots' results: the network is shared, and the keys keep them apart.
The launches are ``--insecure``: each default launch admits only its own sessions, so launches
that share a network share credentials of the user's own (``--credentials``/``--users``) or none.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
from pathlib import Path

import pytest
import zenoh

from actors.agent.config import apply_overrides, load_config
from actors.body.kinematic_sim import KinematicSim
from actors.body.lockstep import run_lockstep
from actors.controller.core import Controller
from bridge import messages as m
from bridge.keys import Keys
from bridge.session import Endpoints, free_loopback_endpoint, open_session
from tests.conftest import ROOT, wait_for
from world.generator import generate_maze
from world.geometry import build_world
from world.maze_file import format_maze, load_maze

ROBOTS = (("SWEN", 21), ("NWES", 22), ("ESWN", 23))
"""(priority list, seed of the robot's generated 6x6 maze)."""


def solo_result(maze_file: Path, priority: str) -> m.RunResult:
    """The run alone: the launch's own configuration, controller and kinematic body in process."""
    cfg = apply_overrides(load_config(ROOT / "config.conf"), priority=priority, maze=maze_file)
    sim = KinematicSim(world=build_world(load_maze(maze_file), corridor_m=cfg.corridor_m, wall_m=cfg.wall_m),
                       seed=cfg.robot.seed)
    ctl = Controller(config=cfg.robot)
    result = run_lockstep(sim, ctl)
    assert result is not None
    return result


@pytest.fixture(scope="module")
def fleet(tmp_path_factory: pytest.TempPathFactory) -> list[dict]:
    """Launch the three robots at once and wait for them; what each robot did and what the spy heard."""
    base = tmp_path_factory.mktemp("fleet")
    hub = free_loopback_endpoint()
    spy = open_session(Endpoints(connect=(hub,)))
    heard: dict[str, m.RunResult] = {}
    lock = threading.Lock()

    def on_result(sample: zenoh.Sample) -> None:
        with lock:
            heard[str(sample.key_expr).split("/")[1]] = m.decode(sample.payload.to_bytes(), m.RunResult)

    sub = spy.declare_subscriber("mp/*/controller/result", on_result)
    robots, procs = [], []
    try:
        for k, (priority, seed) in enumerate(ROBOTS):
            maze_file = base / f"maze_{k}.txt"
            maze_file.write_text(format_maze(generate_maze(width=6, height=6, seed=seed)))
            keys = Keys(robot=f"fleet{os.getpid()}_{k}")
            listen = hub if k == 0 else free_loopback_endpoint()
            argv = [sys.executable, "launch.py", "--body", "kinematic", "--maze", str(maze_file), "--priority", priority,
                    "--robot", keys.robot, "--listen", listen, "--out", str(base / f"out_{k}"),
                    "--store", str(base / f"store_{k}.jsonl"), "--insecure"]
            if k > 0:
                argv += ["--connect", hub]
            robots.append({"keys": keys, "maze": maze_file, "priority": priority, "out": base / f"out_{k}"})
            procs.append(subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
        for robot, proc in zip(robots, procs):
            robot["stdout"], robot["stderr"] = proc.communicate(timeout=150)
            robot["status"] = proc.returncode
        wait_for(lambda: len(heard) == len(ROBOTS), timeout_s=2.0)
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        sub.undeclare()
        spy.close()
    for robot in robots:
        robot["heard"] = heard.get(robot["keys"].robot)
    return robots


@pytest.mark.parametrize("k", range(len(ROBOTS)))
def test_each_robot_solves_its_maze_with_the_tree_it_has_alone(fleet: list[dict], k: int) -> None:
    robot = fleet[k]
    assert robot["status"] == 0, robot["stderr"]
    record = json.loads((robot["out"] / "run.json").read_text())
    solo = solo_result(robot["maze"], robot["priority"])
    assert record["solved"] is True and record["collisions"] == 0
    assert record["maze"] == load_maze(robot["maze"]).name
    assert record["tree_dict"] == solo.tree_dict
    assert (record["number_of_nodes"], record["number_of_dead_end"]) == (solo.number_of_nodes, solo.number_of_dead_end)
    assert record["trajectory"] == solo.trajectory


def test_the_robots_share_one_network_and_their_runs_differ(fleet: list[dict]) -> None:
    """The spy on robot 0's hub heard every robot's result, each the one its agent recorded."""
    trees = []
    for robot in fleet:
        record = json.loads((robot["out"] / "run.json").read_text())
        assert robot["heard"] is not None, f"robot {robot['keys'].robot} not heard on the shared hub"
        assert robot["heard"].tree_dict == record["tree_dict"]
        trees.append(json.dumps(record["tree_dict"], sort_keys=True))
    assert len(set(trees)) == len(fleet)  # so no robot could pass with another's run


def test_each_controller_ran_exactly_its_own_run(fleet: list[dict]) -> None:
    for robot in fleet:
        log = (robot["out"] / "logs" / "controller.log").read_text()
        started = [line for line in log.splitlines() if "] -> run " in line and line.endswith(" started")]
        assert len(started) == 1 and robot["out"].name in started[0], started

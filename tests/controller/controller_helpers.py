"""Helpers of the controller tests: a scripted fake body and an in-process kinematic run.

A uniquely named module (not conftest.py) so that `from controller_helpers import ...` cannot pick
up another directory's conftest when pytest runs several test folders.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from actors.body.kinematic_sim import KinematicSim
from actors.body.lockstep import run_lockstep
from world.robot_model import FREENOVE_4WD
from actors.controller.base import ControllerBase
from actors.controller.core import Controller
from bridge.messages import ControllerConfig, Decision, Frame, RunResult, TreeSnapshot
from world.geometry import World, build_world
from world.maze_file import STEP, Cell, Maze, load_maze

MAZE_1 = Path(__file__).resolve().parents[2] / "mazes" / "maze_1.txt"


def run_kinematic(maze_path: Path | str | Maze, config: ControllerConfig, *,
                  world: World | None = None,
                  events: list[Decision | TreeSnapshot] | None = None) -> tuple[RunResult, int]:
    """Run a controller against the kinematic body in process, to the end of the run.

    Returns the run's result and the number of wall contacts the body counted. The maze is a
    file or a Maze; ``world`` replaces the world built from it (e.g. one whose gate cannot be
    reached); ``events``, if given, collects every drained Decision and TreeSnapshot.
    """
    result, sim = run_kinematic_sim(maze_path, config, world=world, events=events)
    return result, sim.truth().contacts


def run_kinematic_sim(maze_path: Path | str | Maze, config: ControllerConfig, *,
                      world: World | None = None,
                      events: list[Decision | TreeSnapshot] | None = None
                      ) -> tuple[RunResult, KinematicSim]:
    """``run_kinematic`` that returns the body itself, for its ground truth (e.g. the distance
    travelled, ``sim.truth().distance_m``)."""
    maze = maze_path if isinstance(maze_path, Maze) else load_maze(maze_path)
    sim = KinematicSim(world=world or build_world(maze), model=FREENOVE_4WD)
    ctl = Controller(config=config, model=FREENOVE_4WD)
    result = run_lockstep(sim, ctl, on_events=events.extend if events is not None else None)
    assert result is not None
    return result, sim


Readings = Callable[["FakeBody"], tuple[float | None, float | None, float | None]]


class FakeBody:
    """A body without walls: it turns and travels as commanded, its readings are scripted.

    ``readings(body)`` returns (front_m, left_m, right_m) for the current pose; ``spin_gain``
    scales the yaw rate it achieves (0: wheels that slip, the yaw never changes); ``gate(body)``
    says whether the exit gate sees the robot.
    """

    def __init__(self, *, readings: Readings, yaw_deg: float = 90.0, spin_gain: float = 1.0,
                 gate: Callable[[FakeBody], bool] = lambda body: False) -> None:
        self.readings = readings
        self.gate = gate
        self.yaw_deg = yaw_deg
        self.spin_gain = spin_gain
        self.t_s = 0.0
        self.travelled_m = 0.0
        self.seq = 0

    def frame(self) -> Frame:
        front, left, right = self.readings(self)
        return Frame(seq=self.seq, t_s=self.t_s, front_m=front, left_m=left, right_m=right,
                     yaw_deg=self.yaw_deg, gate=self.gate(self))

    def apply(self, left_rad_s: float, right_rad_s: float) -> None:
        v, w = FREENOVE_4WD.body_twist(left_rad_s, right_rad_s)
        dt = FREENOVE_4WD.control_period_s
        self.yaw_deg = (self.yaw_deg + self.spin_gain * math.degrees(w * dt) + 180.0) % 360.0 - 180.0
        self.travelled_m += v * dt
        self.t_s = round(self.t_s + dt, 9)
        self.seq += 1


def drive(ctl: ControllerBase, body: FakeBody, *, max_steps: int = 5000) -> list[tuple[float, float]]:
    """Step a controller against a fake body until it finishes (or max_steps); the wheels sent."""
    sent: list[tuple[float, float]] = []
    for _ in range(max_steps):
        wheels = ctl.step(body.frame())
        sent.append(wheels)
        if ctl.finished:
            break
        body.apply(*wheels)
    return sent


# --- an independent cell-level oracle of the report's exploration --------------------------

_LEFT = {"N": "W", "W": "S", "S": "E", "E": "N"}
_RIGHT = {v: k for k, v in _LEFT.items()}
_BACK = {"N": "S", "S": "N", "E": "W", "W": "E"}
_NAME = {"N": "NORTH", "S": "SOUTH", "E": "EAST", "W": "WEST"}
_HEADING = {0.0: "E", 90.0: "N", 180.0: "W", -90.0: "S"}


def oracle_run(maze: Maze, priority: list[str]) -> tuple[dict[str, dict[str, str]], int, int, list[str]]:
    """What intelligence ``low`` must produce on a maze, worked out cell by cell with no
    geometry: (tree_dict, number_of_nodes, number_of_dead_end, trajectory).

    The robot stops to sense in the first cell with a side opening or a front wall; the tree
    rules of SPEC §6 are re-stated here on plain dicts, independently of actors.controller.
    """
    order = [p[0] for p in priority]

    def inside(c: Cell) -> bool:
        return 0 <= c[0] < maze.width and 0 <= c[1] < maze.height

    root: dict[str, Any] = {"name": "root", "action": None, "type": "E", "parent": None, "kids": {}}
    node = root
    count, dead, mode = 1, 0, "EXPLORING"
    traj: list[str] = []
    cell, h = maze.start, _HEADING[maze.start_heading_deg]
    while inside(cell) and cell not in maze.goal_cells:
        sides = {"R": _RIGHT[h], "L": _LEFT[h], "M": h}
        open_slots = [s for s in "RLM" if maze.is_open(cell, sides[s])]
        if mode == "EXPLORING" and not open_slots:
            mode = "ESCAPING"
        if mode == "EXPLORING":
            choices = [sides[s] for s in open_slots]
            choice = choices[0] if len(choices) == 1 else next(p for p in order if p in choices)
            for s in open_slots:
                if s not in node["kids"]:
                    count += 1
                    node["kids"][s] = {"name": f"{s}_n{count}", "action": sides[s], "type": "O",
                                       "parent": node, "kids": {}}
            node["type"] = "E"
            node = next(k for k in node["kids"].values() if k["action"] == choice)
        else:
            observed = [k["action"] for k in node["kids"].values() if k["type"] == "O"]
            if not observed and node is root:
                raise AssertionError("oracle: maze fully explored, no exit")
            choice = (observed[0] if len(observed) == 1 else next(p for p in order if p in observed)
                      ) if observed else _BACK[node["action"]]
            if all(k["type"] == "D" for k in node["kids"].values()):
                node["type"], dead, node = "D", dead + 1, node["parent"]
            else:
                node = next(k for k in node["kids"].values() if k["action"] == choice)
            if node["type"] == "O":
                mode = "EXPLORING"
        h = choice
        if not traj or traj[-1] != _NAME[h]:
            traj.append(_NAME[h])
        while True:  # run to the next place where the robot senses
            cell = (cell[0] + STEP[h][0], cell[1] + STEP[h][1])
            if not inside(cell) or cell in maze.goal_cells:
                break
            if maze.is_open(cell, _LEFT[h]) or maze.is_open(cell, _RIGHT[h]) or not maze.is_open(cell, h):
                break
    node["name"], node["type"] = "FINAL", "F"
    tree: dict[str, dict[str, str]] = {}

    def visit(n: dict[str, Any]) -> None:
        kids = [(s, n["kids"][s]) for s in "LMR" if s in n["kids"]]
        tree[n["name"]] = {k["name"]: f"({s} , {k['action']} , {k['type']})" for s, k in kids}
        for _, k in kids:
            visit(k)

    visit(root)
    return tree, count, dead, traj

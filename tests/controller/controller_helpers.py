"""Helpers of the controller tests: a scripted fake body and an in-process kinematic run.

A uniquely named module (not conftest.py) so that `from controller_helpers import ...` cannot pick
up another directory's conftest when pytest runs several test folders.
"""

from __future__ import annotations

import math
from pathlib import Path

from actors.body.kinematic_sim import KinematicSim
from actors.body.robot_model import FREENOVE_4WD
from actors.controller.core import Controller
from bridge.messages import ControllerConfig, Frame, RunResult
from world.geometry import World, build_world
from world.maze_file import load_maze

MAZE_1 = Path(__file__).resolve().parents[2] / "mazes" / "maze_1.txt"


def run_kinematic(maze_path: Path | str, config: ControllerConfig, *,
                  world: World | None = None, events: list | None = None) -> tuple[RunResult, int]:
    """Run a controller against the kinematic body in process, to the end of the run.

    Returns the run's result and the number of wall contacts the body counted. ``world``
    replaces the world built from the maze file (e.g. one whose gate cannot be reached);
    ``events``, if given, collects every drained Decision and TreeSnapshot.
    """
    sim = KinematicSim(world=world or build_world(load_maze(maze_path)), model=FREENOVE_4WD)
    ctl = Controller(config=config, model=FREENOVE_4WD)
    seq = 0
    while not ctl.finished:
        front, left, right, yaw, gate = sim.sense()
        frame = Frame(seq=seq, t_s=sim.time_s, front_m=front, left_m=left, right_m=right,
                      yaw_deg=yaw, gate=gate)
        sim.apply(*ctl.step(frame))
        drained = ctl.drain_events()
        if events is not None:
            events.extend(drained)
        seq += 1
    assert ctl.result is not None
    return ctl.result, sim.truth()[4]


class FakeBody:
    """A body without walls: it turns and travels as commanded, its readings are scripted.

    ``readings(body)`` returns (front_m, left_m, right_m) for the current pose; ``spin_gain``
    scales the yaw rate it achieves (0: wheels that slip, the yaw never changes); ``gate(body)``
    says whether the exit gate sees the robot.
    """

    def __init__(self, *, readings, yaw_deg: float = 90.0, spin_gain: float = 1.0,
                 gate=lambda body: False) -> None:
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


def drive(ctl: Controller, body: FakeBody, *, max_steps: int = 5000) -> list[tuple[float, float]]:
    """Step a controller against a fake body until it finishes (or max_steps); the wheels sent."""
    sent = []
    for _ in range(max_steps):
        wheels = ctl.step(body.frame())
        sent.append(wheels)
        if ctl.finished:
            break
        body.apply(*wheels)
    return sent

"""The robot-time budget of a run: past it, the controller ends the run as a failure.

A depth-first exploration of a perfect maze of N cells drives each of its N - 1 corridors at most
twice (there and back) and stops to sense at most twice per cell; at the slowest settings a stop
costs up to SECONDS_PER_STOP (pauses and a quarter to a half turn at rot_speed 2). The budget is
that worst case with a margin, so that a robot that loops (a stuck sensor hiding an opening, a
maze with a cycle) ends cleanly, while no honest exploration comes near it: at speed 5 the
generated 4x4 to 16x16 mazes need at most 7.6 s per cell, the budget gives 20.6 s.
"""

from __future__ import annotations

from world.robot_model import FREENOVE_4WD, RobotModel
from bridge.messages import ControllerConfig
from world.geometry import World

SECONDS_PER_STOP = 3.5
MARGIN = 1.5


def robot_time_budget_s(*, world: World, config: ControllerConfig, model: RobotModel = FREENOVE_4WD) -> float:
    """MARGIN x cells x (2 pitches at the configured speed + 2 stops): 1074 s for Maze_1 at speed 8."""
    cells = world.maze.width * world.maze.height
    drive_s = 2.0 * world.pitch_m / model.linear_speed_m_s(config.speed)
    return MARGIN * cells * (drive_s + 2.0 * SECONDS_PER_STOP)

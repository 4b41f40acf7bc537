"""MetalPhoenix as a Python API: explore a maze, keep a robot warm, or train in a Gymnasium env.

- ``explore(maze=..., body=..., priority=...)``: one run, as ``launch.py`` runs it (the actor
  processes over Zenoh), its run.json as an ``ExploreResult``.
- ``Robot(body=...)``: the actors started once; ``robot.explore(maze=..., priority=...)`` runs
  maze after maze on them, each run the run a separate launch makes.
- ``MetalPhoenix/Maze-v0``: registered with Gymnasium on import (when it is installed).

docs/api.md has an example of each.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path
from typing import Any

from metalphoenix.launching import Report, explore_with, options_of
from metalphoenix.result import BadInput, ExploreResult, NoResults
from metalphoenix.robot import Robot, RobotStopped

__all__ = ["BadInput", "ExploreResult", "NoResults", "Robot", "RobotStopped", "explore"]

ENV_ID = "MetalPhoenix/Maze-v0"


def explore(*, maze: str | Path | None = None, body: str = "pybullet", priority: str | None = None,
            strategy: str | None = None, report: Report | None = None, **options: Any) -> ExploreResult:
    """Explore one maze as ``launch.py`` does, with the same options by the same names (``out``,
    ``speed``, ``intelligence``, ``seed``, ``noise``, ``fault``, ``config``, ``store``, ...); the
    run's result. report is told the launch's verdicts (default: the ``metalphoenix`` logger).

    BadInput: an option, file or folder no run can use (one line); NoResults: run.json could not
    be written. A failed run is a result with ``solved`` False and its ``failure``.
    """
    return explore_with(options_of(maze=maze, body=body, priority=priority, strategy=strategy, **options),
                        report=report)


if importlib.util.find_spec("gymnasium") is not None:
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="metalphoenix.gym_env:MazeEnv")

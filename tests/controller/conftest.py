"""Controller test helpers, re-exported here: ``run_kinematic(maze_path, config)`` runs a
controller against the kinematic body in process. Tests import them from ``controller_helpers``
(a unique module name), never from ``conftest``."""

from __future__ import annotations

from controller_helpers import MAZE_1, FakeBody, drive, run_kinematic

__all__ = ["MAZE_1", "FakeBody", "drive", "run_kinematic"]

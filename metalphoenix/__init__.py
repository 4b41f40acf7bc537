"""MetalPhoenix as a Python API: explore a maze, keep a robot warm, or train in a Gymnasium env.

- ``explore(maze=..., body=..., priority=...)``: one run, as ``launch.py`` runs it (the four
  actor processes over Zenoh), its run.json as an ``ExploreResult``.
- ``Robot(body=...)``: the actors started once; ``robot.explore(...)`` runs maze after maze.
- ``MetalPhoenix/Maze-v0``: registered with Gymnasium on import (when it is installed).

docs/api.md has an example of each.
"""

from __future__ import annotations

import importlib.util

if importlib.util.find_spec("gymnasium") is not None:
    from metalphoenix.gym_env import register_env

    register_env()

"""Controller test fixtures. The helpers (``run_kinematic(maze_path, config)``, the fake body,
the oracle) live in ``controller_helpers`` and are re-exported here; tests import them from
``controller_helpers`` (a unique module name), never from ``conftest``."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from controller_helpers import MAZE_1, FakeBody, drive, oracle_run, run_kinematic

__all__ = ["MAZE_1", "FakeBody", "drive", "oracle_run", "run_kinematic"]

REFERENCE_PATH = Path(__file__).resolve().parents[1] / "data" / "maze_1_published_runs.json"


@pytest.fixture(scope="session")
def reference_runs() -> dict:
    """The published Maze_1 runs (SPEC §7)."""
    return json.loads(REFERENCE_PATH.read_text())

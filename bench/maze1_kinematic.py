"""Maze_1 with the kinematic body: launch to results written, against the bare algorithm.

Prints the whole system's wall time (launch.py: four processes over Zenoh) for the report's
two runs, the ratio of wall time to robot time, and, as the baseline measured in the same run,
the same run in one process (controller and kinematic body in lockstep, no Zenoh).

    python -m bench.maze1_kinematic
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

from actors.agent.results import RunRecord, read_run_json
from actors.body.kinematic_sim import KinematicSim
from actors.body.lockstep import run_lockstep
from actors.controller.core import Controller
from bridge.messages import ControllerConfig
from bridge.session import free_loopback_endpoint
from world.enums import Compass
from world.geometry import build_world
from world.maze_file import load_maze

ROOT = Path(__file__).resolve().parents[1]
MAZE_1 = ROOT / "mazes" / "maze_1.txt"
RUNS = {"SWEN": 10.0, "NWES": 8.0}
TARGET_WALL_S = 10.0


def in_process(priority: str, speed: float) -> tuple[float, float]:
    config = ControllerConfig(priority_list=[Compass.parse(c).name for c in priority], speed=speed)
    t0 = time.perf_counter()
    result = run_lockstep(KinematicSim(world=build_world(load_maze(MAZE_1))), Controller(config=config))
    assert result is not None
    return time.perf_counter() - t0, result.t_s


def whole_system(priority: str, speed: float) -> tuple[float, RunRecord]:
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "launch.py", "--body", "kinematic", "--maze", str(MAZE_1), "--priority", priority,
                        "--speed", str(speed), "--listen", free_loopback_endpoint(), "--out", out],
                       cwd=ROOT, check=True, capture_output=True)
        wall = time.perf_counter() - t0
        return wall, read_run_json(Path(out) / "run.json")


def main() -> int:
    for priority, speed in RUNS.items():
        base_wall, base_robot = in_process(priority, speed)
        wall, record = whole_system(priority, speed)
        if record.sim_time_s is None:
            raise SystemExit(f"Maze_1 {priority}: the run has no robot time ({record.failure})")
        robot = record.sim_time_s
        print(f"Maze_1 {priority} speed {speed:g}: robot time {robot:.1f} s, solved {record.solved}")
        print(f"  launch to results written : {wall:6.2f} s wall  (target < {TARGET_WALL_S:.0f} s: {'met' if wall < TARGET_WALL_S else 'NOT met'})")
        print(f"  wall / robot time         : {wall / robot:6.4f}  ({robot / wall:.0f}x real time)")
        print(f"  baseline, one process     : {base_wall:6.2f} s wall for {base_robot:.1f} s robot time")
        print(f"  ratio whole / baseline    : {wall / base_wall:6.1f}x (process start-up, Zenoh round trips, logging)")
    return 0


if __name__ == "__main__":
    sys.exit(main())

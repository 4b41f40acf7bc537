"""Intelligence low vs high on generated mazes: distance driven ÷ shortest path.

For each of 20 seeded mazes (6x6 to 12x12) a ``low`` run, its solved run put in a store, then a
``high`` run with the store's best route of that maze (the second run of each maze). Both run in
process on the kinematic body. Prints one line per maze and the median and mean ratios; asserts
nothing. The ratio can be under 1: the shortest path is counted centre to centre, and the robot
stops short of a corner cell's centre (safe_dist) and sees the gate with its nose.

    python -m bench.intelligence [--mazes 20] [--speed 8]
"""

from __future__ import annotations

import statistics
import tempfile
from pathlib import Path

from bridge import prologue
from actors.agent.store import RunStore, StoredRun, final_route
from actors.body.kinematic_sim import KinematicSim
from actors.body.lockstep import run_lockstep
from world.robot_model import FREENOVE_4WD
from actors.controller.core import Controller
from bridge.messages import ControllerConfig, RunResult
from world.generator import generate_maze
from world.geometry import build_world
from world.maze_file import Maze

PRIORITY = ["NORTH", "WEST", "EAST", "SOUTH"]


def run_in_process(maze: Maze, config: ControllerConfig) -> tuple[RunResult, float]:
    """One run of the controller on the kinematic body: its result and the distance driven."""
    sim = KinematicSim(world=build_world(maze), model=FREENOVE_4WD)
    ctl = Controller(config=config, model=FREENOVE_4WD)
    result = run_lockstep(sim, ctl)
    assert result is not None
    return result, sim.truth().distance_m


def main(argv: list[str] | None = None) -> int:
    parser = prologue.parser("python -m bench.intelligence", __doc__)
    parser.add_argument("--mazes", type=int, default=20, help="number of generated mazes (default %(default)s)")
    parser.add_argument("--speed", type=float, default=8.0, help="wheel speed, rad/s (default %(default)s)")
    args = parser.parse_args(argv)
    low = ControllerConfig(speed=args.speed, priority_list=PRIORITY, intelligence="low")
    ratios: dict[str, list[float]] = {"low": [], "high": []}
    print(f"{'maze':<16}{'shortest m':>11}{'low':>8}{'high':>8}{'dead ends':>11}{'robot s':>15}")
    with tempfile.TemporaryDirectory() as tmp:
        store = RunStore(path=Path(tmp) / "store.jsonl")
        for seed in range(args.mazes):
            side = 6 + seed % 7
            maze = generate_maze(width=side, height=6 + (seed * 3) % 7, seed=seed)
            key = f"bench-{maze.name}"  # stands in for the hash of a maze file
            shortest_m = build_world(maze).shortest_path_m()
            first, first_m = run_in_process(maze, low)
            if first.solved:
                store.append(StoredRun(maze_hash=key, maze=maze.name, cells=maze.width * maze.height,
                                       priority_list=PRIORITY, intelligence="low", guided=False, sim_time_s=first.t_s,
                                       distance_m=first_m, number_of_dead_end=first.number_of_dead_end,
                                       route=final_route(first.tree_dict)))
            route = store.best_route(key) or []
            second, second_m = run_in_process(maze, ControllerConfig(
                speed=args.speed, priority_list=PRIORITY, intelligence="high", route=route))
            if not (first.solved and second.solved):
                print(f"{maze.name:<16} not solved: low {first.failure}, high {second.failure}")
                continue
            ratios["low"].append(first_m / shortest_m)
            ratios["high"].append(second_m / shortest_m)
            print(f"{maze.name:<16}{shortest_m:>11.2f}{ratios['low'][-1]:>8.2f}{ratios['high'][-1]:>8.2f}"
                  f"{first.number_of_dead_end:>6} -> {second.number_of_dead_end:<2}"
                  f"{first.t_s:>8.0f} -> {second.t_s:<5.0f}")
    for name, values in ratios.items():
        if values:
            print(f"{name:<5} distance / shortest path over {len(values)} mazes: "
                  f"median {statistics.median(values):.3f}, mean {statistics.mean(values):.3f}, "
                  f"max {max(values):.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

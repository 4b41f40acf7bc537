"""Strategies compared: distance driven ÷ shortest path, every registered strategy.

- a strategy for perfect mazes only (tree, the report's search) on 20 perfect 16x16 mazes, where
  it is at home, and on the contest mazes, counting how many it ends on with the loop message;
- a strategy for mazes with loops (Trémaux, flood fill) on the 40 contest mazes with loops
  (16x16, 5 to 40 loops, 2x2 centre goal; world.loops.contest_mazes);
- of a strategy with a speed run (flood fill): its search run (start to the first goal cell), its
  whole run (search, return, speed run) and its speed run alone; the speed run's target is at
  most 1.05 on the mazes where the explored map holds a shortest path.

Everything runs in process on the kinematic body, over two processes. ``--pybullet N`` also runs
the strategies for mazes with loops on the first N contest mazes with the PyBullet body (about 5
to 30 s of wall time a run). Prints the median and mean of each ratio and every failure; asserts nothing. A ratio
can be under 1: the shortest path is counted centre to centre, and the gate sees the robot's nose.

    python -m bench.strategies [--pybullet 10]
"""

from __future__ import annotations

import logging
import multiprocessing
import statistics
import time
from dataclasses import dataclass
from typing import Any

from actors.body.lockstep import DelayedWheels, frame_of
from actors.body.readings import GroundTruth
from actors.body.registry import BodyCore, get_body
from actors.controller.cell_controller import CellController
from world.enums import Compass, Mode
from actors.controller.localisation import LOOP_FAILURE
from actors.controller.strategies import make_controller, strategies
from actors.controller.strategies.floodfill import shortest_known_path
from bridge import prologue
from bridge.messages import ControllerConfig, Decision
from world.generator import generate_maze
from world.geometry import build_world
from world.loops import contest_mazes
from world.maze_file import Maze

StrategyName = str
"""A registered strategy's name (actors.controller.strategies.strategies())."""
Job = tuple[Maze, StrategyName, str]
"""(maze, strategy, body kind) of one run."""

PRIORITY = ["NORTH", "EAST", "WEST", "SOUTH"]
SPEED_RUN_TARGET = 1.05
MAX_PERIODS = 150_000


@dataclass(frozen=True, kw_only=True)
class Outcome:
    """One run: how it ended and the distances the ratios need (metres, ground truth)."""

    maze: str
    strategy: str
    body: str
    solved: bool
    failure: str | None
    contacts: int
    shortest_m: float
    distance_m: float
    search_m: float | None = None
    speed_run_m: float | None = None
    map_holds_shortest: bool = False
    map_errors: int = 0
    robot_s: float = 0.0
    wall_s: float = 0.0


def _truth(sim: BodyCore) -> GroundTruth:
    truth = sim.truth()
    assert truth is not None, "a simulated body has a ground truth"
    return truth


def run(job: Job) -> Outcome:
    """Explore maze with strategy on body (a pool worker)."""
    maze, strategy, body = job
    logging.disable(logging.CRITICAL)  # failures are counted and printed by report()
    world = build_world(maze)
    sim = get_body(body).make(world=world, noise_sigma_m=0.0, seed=0)
    config = ControllerConfig(strategy=strategy, speed=10.0, rot_speed=4.0, priority_list=PRIORITY,
                              start_cell=maze.start, goal_cells=sorted(maze.goal_cells))
    ctl = make_controller(config)
    marks: dict[Mode, float] = {}
    """Where (distance, metres) each mode was first decided."""
    delayed = DelayedWheels(core=sim)
    t0 = time.perf_counter()
    try:
        for seq in range(MAX_PERIODS):
            wheels = ctl.step(frame_of(sim, seq))
            for event in ctl.drain_events():
                if isinstance(event, Decision) and event.mode not in marks:
                    marks[event.mode] = _truth(sim).distance_m
            delayed.step(wheels)
            if ctl.finished:
                break
        truth = _truth(sim)
    finally:
        sim.close()
    result = ctl.result
    extra: dict[str, Any] = {}
    if isinstance(ctl, CellController):
        extra["map_errors"] = len(ctl.cell_map.mismatches(maze))
        if Mode.SPEED_RUN in marks:
            known = shortest_known_path(ctl.cell_map, maze.start, Compass.NORTH, maze.goal_cells)
            extra.update(search_m=marks[Mode.RETURNING], speed_run_m=truth.distance_m - marks[Mode.SPEED_RUN],
                         map_holds_shortest=known is not None and len(known) == len(world.shortest_path_cells()))
    return Outcome(maze=maze.name, strategy=strategy, body=body,
                   solved=result is not None and result.solved,
                   failure=result.failure if result is not None else f"not finished in {MAX_PERIODS} periods",
                   contacts=truth.contacts, shortest_m=world.shortest_path_m(), distance_m=truth.distance_m,
                   robot_s=result.t_s if result else 0.0, wall_s=time.perf_counter() - t0, **extra)


def _stats(label: str, ratios: list[float]) -> str:
    if not ratios:
        return f"  {label:<40} (none)"
    return (f"  {label:<40} median {statistics.median(ratios):6.2f}   mean {statistics.fmean(ratios):6.2f}"
            f"   max {max(ratios):6.2f}   n {len(ratios)}")


def report(outcomes: list[Outcome]) -> None:
    for body in sorted({o.body for o in outcomes}, reverse=True):
        mine = [o for o in outcomes if o.body == body]
        print(f"\n{body} body")
        for strategy, cls in strategies().items():
            where = "mazes with loops" if cls.loops else "perfect mazes"
            runs = [o for o in mine if o.strategy == strategy and o.maze.startswith("gen_") == (not cls.loops)]
            if not runs:
                continue
            solved = [o for o in runs if o.solved]
            print(f"{strategy} on {len(runs)} {where}: {len(solved)} solved, "
                  f"{sum(o.contacts for o in runs)} contacts, {sum(o.map_errors for o in runs)} map errors, "
                  f"{sum(o.robot_s for o in runs):.0f} s robot time, {sum(o.wall_s for o in runs):.0f} s wall")
            print(_stats("distance / shortest path (whole run)", [o.distance_m / o.shortest_m for o in solved]))
            if any(o.search_m is not None for o in runs):
                print(_stats("search run / shortest path", [(o.search_m or 0.0) / o.shortest_m for o in solved if o.search_m]))
                held = [o.speed_run_m / o.shortest_m for o in solved if o.map_holds_shortest and o.speed_run_m is not None]
                print(_stats("speed run / shortest path (map holds it)", held))
                print(f"  speed run target <= {SPEED_RUN_TARGET}: "
                      f"{'met' if held and max(held) <= SPEED_RUN_TARGET else 'NOT met'} "
                      f"({len(held)} of {len(solved)} maps hold a shortest path)")
            for o in runs:
                if not o.solved:
                    print(f"  FAILED {o.maze}: {o.failure}")
        for strategy, cls in strategies().items():
            loops = [o for o in mine if o.strategy == strategy and not cls.loops and o.maze.startswith("loops_")]
            if loops:
                ended = sum(o.failure == LOOP_FAILURE for o in loops)
                print(f"{strategy} on the {len(loops)} mazes with loops: {ended} ended with \"{LOOP_FAILURE}\", "
                      f"{sum(o.solved for o in loops)} solved before any revisit, "
                      f"{len(loops) - ended - sum(o.solved for o in loops)} other endings")


def main(argv: list[str] | None = None) -> int:
    parser = prologue.parser("python -m bench.strategies", __doc__)
    parser.add_argument("--pybullet", type=int, default=0, metavar="N",
                        help="also run the strategies for mazes with loops on the first N contest mazes with the "
                        "PyBullet body")
    args = parser.parse_args(argv)
    loops = contest_mazes()
    perfect = [generate_maze(width=16, height=16, seed=seed) for seed in range(20)]
    with_loops = [name for name, cls in strategies().items() if cls.loops]
    perfect_only = [name for name, cls in strategies().items() if not cls.loops]
    jobs: list[Job] = [(m, s, "kinematic") for s in with_loops + perfect_only for m in loops]
    jobs += [(m, s, "kinematic") for s in perfect_only for m in perfect]
    jobs = [(m, s, "pybullet") for s in with_loops for m in loops[:args.pybullet]] + jobs
    t0 = time.perf_counter()
    with multiprocessing.get_context("spawn").Pool(2) as pool:
        outcomes = list(pool.imap_unordered(run, jobs))
    report(outcomes)
    print(f"\n{len(jobs)} runs in {time.perf_counter() - t0:.0f} s wall")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Contest scoring: micromouse against flood fill on 16x16 mazes with loops, in the same run.

The suite: the 40 generated contest mazes (world.loops.contest_mazes) and every 16x16 maze of
``mazes/`` with a goal and loops (``mazes/contest/``: generated loop mazes, and classic layouts of
long corridors from world.loops.generate_corridor_maze).
Each run is scored as a contest scores it: the search (start, goal, back to the start: until
the speed run begins) and the speed run, each with its distance (ground truth) and robot time.
Printed per strategy and body: search distance ÷ shortest path (median, max), the speed runs
whose planned route is a shortest path, speed-run distance ÷ shortest path and time, contacts
and map errors (every side of a visited cell against the real maze). Kinematic body by default;
``--pybullet N`` also runs micromouse on the first N mazes of the suite with the PyBullet body.
One line per run as it ends, then the table; asserts nothing.

    python -m bench.micromouse [--mazes 40] [--pybullet 10] [--jobs 2]
"""

from __future__ import annotations

import logging
import multiprocessing
import statistics
import time
from dataclasses import dataclass
from pathlib import Path

from actors.body.lockstep import DelayedWheels, frame_of
from actors.body.registry import get_body
from actors.controller.cell_controller import CellController
from actors.controller.strategies import make_controller
from bridge import prologue
from bridge.messages import ControllerConfig, Decision
from world.enums import Mode
from world.geometry import build_world
from world.loops import contest_mazes
from world.maze_file import Maze, MazeError, load_maze

PRIORITY = ["NORTH", "EAST", "WEST", "SOUTH"]
MAX_PERIODS = 200_000
MAZES = Path(__file__).resolve().parent.parent / "mazes"
STRATEGIES = ("floodfill", "micromouse")
SEARCH_TARGET = 4.0
"""Search distance ÷ shortest path: the median aimed at."""

Job = tuple[Maze, str, str]
"""(maze, strategy, body kind) of one run."""


@dataclass(frozen=True, kw_only=True)
class Score:
    """One run, scored: distances in metres (ground truth), times in robot seconds."""

    maze: str
    strategy: str
    body: str
    solved: bool
    failure: str | None
    contacts: int
    map_errors: int
    shortest_m: float
    shortest_cells: int
    search_m: float = 0.0
    search_s: float = 0.0
    speed_run_m: float = 0.0
    speed_run_s: float = 0.0
    speed_run_cells: int = 0
    wall_s: float = 0.0


def shipped_mazes(folder: Path = MAZES, *, size: int = 16) -> list[Maze]:
    """The size x size mazes of folder with goal cells and loops, by file name."""
    out = []
    for path in sorted(folder.rglob("*.txt")):
        try:
            maze = load_maze(path, allow_loops=True)
        except MazeError:
            continue
        graph = maze.graph()
        if (maze.width, maze.height) == (size, size) and maze.goal_cells and \
                graph.number_of_edges() >= graph.number_of_nodes():
            out.append(maze)
    return out


def run(job: Job) -> Score:
    """Explore maze with strategy on body, marking where the speed run began (a pool worker)."""
    maze, strategy, body = job
    logging.disable(logging.CRITICAL)
    world = build_world(maze)
    sim = get_body(body).make(world=world, noise_sigma_m=0.0, seed=0)
    config = ControllerConfig(strategy=strategy, speed=10.0, rot_speed=4.0, priority_list=PRIORITY,
                              start_cell=maze.start, goal_cells=sorted(maze.goal_cells))
    ctl = make_controller(config)
    assert isinstance(ctl, CellController), "flood fill and micromouse run on the cell controller"
    delayed = DelayedWheels(core=sim)
    mark: tuple[float, float] | None = None
    """(distance, robot time) where the speed run began."""
    t0 = time.perf_counter()
    frame = None
    try:
        for seq in range(MAX_PERIODS):
            frame = frame_of(sim, seq)
            wheels = ctl.step(frame)
            for event in ctl.drain_events():
                if isinstance(event, Decision) and event.mode is Mode.SPEED_RUN and mark is None:
                    truth = sim.truth()
                    mark = (truth.distance_m if truth else 0.0, event.t_s)
            delayed.step(wheels)
            if ctl.finished:
                break
        truth = sim.truth()
    finally:
        sim.close()
    assert truth is not None and frame is not None
    result = ctl.result
    path = getattr(ctl.strategy, "path", [])
    cells = world.shortest_path_cells()
    base = dict(maze=maze.name, strategy=strategy, body=body, solved=result is not None and result.solved,
                failure=result.failure if result else f"not finished in {MAX_PERIODS} periods",
                contacts=truth.contacts, map_errors=len(ctl.cell_map.mismatches(maze)),
                shortest_m=world.shortest_path_m(), shortest_cells=len(cells) - 1, wall_s=time.perf_counter() - t0)
    if mark is None:
        return Score(**base)  # type: ignore[arg-type]
    end_s = result.t_s if result else frame.t_s
    return Score(**base, search_m=mark[0], search_s=mark[1], speed_run_m=truth.distance_m - mark[0],  # type: ignore[arg-type]
                 speed_run_s=end_s - mark[1], speed_run_cells=len(path) - 1)


def _stats(values: list[float]) -> str:
    if not values:
        return "(none)"
    return f"median {statistics.median(values):5.2f}   max {max(values):5.2f}   mean {statistics.fmean(values):5.2f}"


def report(scores: list[Score]) -> None:
    """The table: per body, per strategy."""
    for body in sorted({s.body for s in scores}, reverse=True):
        print(f"\n{body} body")
        for strategy in STRATEGIES:
            mine = [s for s in scores if s.body == body and s.strategy == strategy]
            if not mine:
                continue
            solved = [s for s in mine if s.solved]
            shortest = [s for s in solved if s.speed_run_cells == s.shortest_cells]
            print(f"{strategy} on {len(mine)} mazes: {len(solved)} solved, {sum(s.contacts for s in mine)} contacts, "
                  f"{sum(s.map_errors for s in mine)} map errors, {sum(s.wall_s for s in mine):.0f} s wall")
            print(f"  search distance / shortest path    {_stats([s.search_m / s.shortest_m for s in solved])}")
            print(f"  speed run / shortest path          {_stats([s.speed_run_m / s.shortest_m for s in solved])}")
            print(f"  search time, robot s               {_stats([s.search_s for s in solved])}")
            print(f"  speed-run time, robot s            {_stats([s.speed_run_s for s in solved])}")
            print(f"  speed run = shortest path          {len(shortest)} of {len(mine)} "
                  f"({100 * len(shortest) / max(len(mine), 1):.0f} %)")
            for s in mine:
                if not s.solved:
                    print(f"  FAILED {s.maze}: {s.failure}")
                elif s.speed_run_cells != s.shortest_cells:
                    print(f"  longer speed run {s.maze}: {s.speed_run_cells} cells, shortest {s.shortest_cells}")
        base = {s.maze: s for s in scores if s.body == body and s.strategy == "floodfill" and s.solved}
        pairs = [(s.search_m / s.shortest_m, base[s.maze].search_m / base[s.maze].shortest_m)
                 for s in scores if s.body == body and s.strategy == "micromouse" and s.solved and s.maze in base]
        if pairs:
            ratio = [mine / theirs for mine, theirs in pairs]
            median = statistics.median(p[0] for p in pairs)
            print(f"micromouse search ÷ flood fill search, same mazes: {_stats(ratio)}   n {len(pairs)}")
            print(f"search median {median:.2f} against the target <= {SEARCH_TARGET}: "
                  f"{'met' if median <= SEARCH_TARGET else 'NOT met'}")


def main(argv: list[str] | None = None) -> int:
    parser = prologue.parser("python -m bench.micromouse", __doc__)
    parser.add_argument("--mazes", type=int, default=40, help="generated contest mazes (default %(default)s)")
    parser.add_argument("--pybullet", type=int, default=0, metavar="N",
                        help="also run micromouse on the first N mazes of the suite with the PyBullet body")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes (default %(default)s)")
    args = parser.parse_args(argv)
    suite = shipped_mazes() + contest_mazes(args.mazes)
    jobs: list[Job] = [(m, s, "kinematic") for m in suite for s in STRATEGIES]
    jobs += [(m, "micromouse", "pybullet") for m in suite[:args.pybullet]]
    print(f"{len(suite)} mazes ({len(suite) - args.mazes} from {MAZES.name}/), {len(jobs)} runs", flush=True)
    t0 = time.perf_counter()
    scores = []
    with multiprocessing.get_context("spawn").Pool(args.jobs) as pool:
        for s in pool.imap_unordered(run, jobs):
            scores.append(s)
            print(f"{s.body:<9} {s.strategy:<10} {s.maze:<24} solved {s.solved!s:<5} search "
                  f"{s.search_m / s.shortest_m:5.2f} speed run {s.speed_run_cells:3d}/{s.shortest_cells:<3d} cells "
                  f"{s.speed_run_s:6.1f} s, {s.contacts} contacts, {s.map_errors} map errors", flush=True)
    report(scores)
    print(f"\n{len(jobs)} runs in {time.perf_counter() - t0:.0f} s wall")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

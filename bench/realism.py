"""Robustness under a realism profile: does the controller hold on the car as its parts behave?

The grid: Maze_1 SWEN at speed 10 and Maze_1 NWES at speed 8 (the published runs), five
generated 8x8 and three generated 12x12 mazes at speed 8, each run once on the ideal body
(pybullet, or ``--body kinematic``; its tree is the reference) and then once per seed under the
profile, in process (Controller + body in lockstep, no Zenoh). Prints the share of runs solved, of runs with exactly
the ideal tree, of runs that ended cleanly with a reason, wall contacts (and the longest, in
control periods), balance events, and the failures by cause. Asserts nothing.

    python -m bench.realism [--realism car] [--body pybullet] [--seeds 20] [--jobs 2]
                            [--only maze_1_SWEN] [--seed 3]

Each run is printed as it ends (seed by seed over the cases), and the runs that failed are
listed again at the end by case and seed; ``--only CASE --seed SEED`` replays one.
"""

from __future__ import annotations

import json
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from bridge import prologue
from bridge.messages import ControllerConfig
from actors.agent.config import for_maze
from actors.body.lockstep import DelayedWheels, frame_of
from actors.body.realism import PROFILES, Realism, make_realistic, with_rangers, parse_realism
from actors.controller.core import Controller
from world.generator import generate_maze
from world.geometry import World, build_world
from world.maze_file import Maze, load_maze

ROOT = Path(__file__).resolve().parents[1]
MAZE_1 = ROOT / "mazes" / "maze_1.txt"
TIME_LIMIT_FACTOR = 3.0
TIME_LIMIT_EXTRA_S = 120.0
"""A run still going after this multiple of the ideal run's robot time (plus this) is stopped."""
TOUCH_PERIODS = 4
"""A wall contact longer than this many control periods (0.2 s) is more than a touch."""


@dataclass(frozen=True, kw_only=True)
class Case:
    """One maze and the configuration it is explored with."""

    name: str
    priority: tuple[str, ...]
    speed: float
    width: int = 0
    height: int = 0
    maze_seed: int = 0

    def maze(self) -> Maze:
        if self.width == 0:
            return load_maze(MAZE_1)
        return generate_maze(width=self.width, height=self.height, seed=self.maze_seed)

    def config(self, world: World, realism: Realism) -> ControllerConfig:
        return for_maze(with_rangers(ControllerConfig(priority_list=list(self.priority), speed=self.speed),
                                     realism), world)


_ORDERS = (("NORTH", "WEST", "EAST", "SOUTH"), ("SOUTH", "WEST", "EAST", "NORTH"), ("EAST", "NORTH", "SOUTH", "WEST"),
           ("WEST", "SOUTH", "NORTH", "EAST"))
CASES: tuple[Case, ...] = (
    Case(name="maze_1_SWEN", priority=("SOUTH", "WEST", "EAST", "NORTH"), speed=10.0),
    Case(name="maze_1_NWES", priority=("NORTH", "WEST", "EAST", "SOUTH"), speed=8.0),
    *(Case(name=f"8x8_s{3000 + k}", priority=_ORDERS[k % 4], speed=8.0, width=8, height=8, maze_seed=3000 + k)
      for k in range(5)),
    *(Case(name=f"12x12_s{3100 + k}", priority=_ORDERS[(k + 1) % 4], speed=8.0, width=12, height=12,
           maze_seed=3100 + k) for k in range(3)),
)


@dataclass(frozen=True, kw_only=True)
class Outcome:
    """One run: how it ended and what it met on the way."""

    case: str
    seed: int
    solved: bool
    failure: str | None
    tree: str
    """The final tree, as canonical JSON (compared with the ideal run's)."""
    robot_s: float
    contacts: int
    longest_contact_periods: int
    balance_events: int
    wall_s: float


def run_case(case: Case, realism_text: str, seed: int, limit_s: float = float("inf"), body: str = "pybullet") -> Outcome:
    """One run of case on the body under the profile with this seed, to its end or the time limit."""
    maze = case.maze()
    world = build_world(maze)
    realism = parse_realism(realism_text)
    core = make_realistic(body, world=world, realism=realism, seed=seed)
    ctl = Controller(config=case.config(world, realism))
    wheels = DelayedWheels(core=core)
    longest = touching = seq = 0
    t0 = time.perf_counter()
    try:
        while not ctl.finished and core.time_s < limit_s:
            wheels.step(ctl.step(frame_of(core, seq)))
            ctl.drain_events()
            seq += 1
            truth = core.truth()
            touching = touching + 1 if truth is not None and truth.in_contact else 0
            longest = max(longest, touching)
        truth = core.truth()
    finally:
        core.close()
    result = ctl.result
    failure = result.failure if result is not None else f"still running after {limit_s:.0f} s of robot time"
    tree = json.dumps(result.tree_dict if result is not None else {}, sort_keys=True)
    return Outcome(case=case.name, seed=seed, solved=bool(result and result.solved), failure=failure, tree=tree,
                   robot_s=core.time_s, contacts=truth.contacts if truth else 0, longest_contact_periods=longest,
                   balance_events=result.balance_events if result is not None else 0,
                   wall_s=time.perf_counter() - t0)


def _job(args: tuple[Case, str, int, float, str]) -> Outcome:
    return run_case(*args)


def measure(*, realism: str, seeds: int | list[int], jobs: int, cases: tuple[Case, ...] = CASES, body: str = "pybullet",
            on_run: Callable[[Outcome, Outcome], None] | None = None) -> tuple[dict[str, Outcome], list[Outcome]]:
    """The ideal run of every case, then every case x seed under the profile (seeds: a count
    from 0, or the seeds themselves), seed by seed over the cases, all on the body; on_run(run,
    its ideal run) hears each run as it ends."""
    seed_list = list(range(seeds)) if isinstance(seeds, int) else seeds
    by_name = {c.name: c for c in cases}
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        ideal = dict(zip(by_name, pool.map(_job, [(c, "ideal", 0, float("inf"), body) for c in cases])))
        work = [(c, realism, s, TIME_LIMIT_FACTOR * ideal[c.name].robot_s + TIME_LIMIT_EXTRA_S, body)
                for s in seed_list for c in cases]
        runs = []
        for run in pool.map(_job, work):
            runs.append(run)
            if on_run is not None:
                on_run(run, ideal[run.case])
    runs.sort(key=lambda r: (list(by_name).index(r.case), r.seed))
    return ideal, runs


def print_run(run: Outcome, ideal: Outcome) -> None:
    """One line per run as it ends (a long grid shows its progress)."""
    verdict = "exact" if run.solved and run.tree == ideal.tree else (run.failure or "solved, another tree")
    print(f"  {run.case} seed {run.seed}: {verdict} ({run.robot_s:.0f} s, {run.balance_events} balance, "
          f"{run.contacts} contacts, longest {run.longest_contact_periods} periods, {run.wall_s:.0f} s wall)",
          flush=True)


def report(realism: str, ideal: dict[str, Outcome], runs: list[Outcome], *, body: str = "pybullet") -> None:
    """Print the figures, per case and over the grid."""
    print(f"realism {realism}: {len(runs)} runs on the {body} body "
          f"({len(runs) // max(1, len(ideal))} seeds x {len(ideal)} cases)")
    print(f"{'case':14} {'ideal':>7} {'solved':>7} {'exact':>6} {'contacts':>8} {'>touch':>6} {'balance':>7} "
          f"{'robot s':>8}")
    for name, base in ideal.items():
        mine = [r for r in runs if r.case == name]
        if not mine:
            continue
        print(f"{name:14} {'ok' if base.solved else 'FAIL':>7} {sum(r.solved for r in mine):>4}/{len(mine):<2} "
              f"{sum(r.tree == base.tree for r in mine):>3}/{len(mine):<2} {sum(r.contacts for r in mine):>8} "
              f"{sum(r.longest_contact_periods > TOUCH_PERIODS for r in mine):>6} "
              f"{sum(r.balance_events for r in mine) / len(mine):>7.1f} "
              f"{sum(r.robot_s for r in mine) / len(mine):>8.1f}")
    n = len(runs) or 1
    solved = sum(r.solved for r in runs)
    exact = sum(r.tree == ideal[r.case].tree for r in runs)
    clean = sum(r.solved or (r.failure is not None and not r.failure.startswith("still running")) for r in runs)
    print(f"solved                    : {solved}/{len(runs)} ({100 * solved / n:.1f} %)")
    print(f"exactly the ideal tree    : {exact}/{len(runs)} ({100 * exact / n:.1f} %; target >= 95 %)")
    print(f"solved or ended cleanly   : {clean}/{len(runs)} ({100 * clean / n:.1f} %; target 100 %)")
    print(f"wall contacts             : {sum(r.contacts for r in runs)} in "
          f"{sum(r.contacts > 0 for r in runs)} runs; longer than a touch ({TOUCH_PERIODS} periods): "
          f"{sum(r.longest_contact_periods > TOUCH_PERIODS for r in runs)} runs")
    print(f"balance events            : {sum(r.balance_events for r in runs)} "
          f"({sum(r.balance_events for r in runs) / n:.2f} a run; ideal: "
          f"{sum(b.balance_events for b in ideal.values())} over {len(ideal)} runs)")
    causes = Counter(r.failure or "solved, another tree" for r in runs if not r.solved or r.tree != ideal[r.case].tree)
    for cause, count in causes.most_common():
        print(f"  {count:3} x {cause}")
    for r in runs:
        if not r.solved or r.tree != ideal[r.case].tree:
            print(f"  failed: {r.case} seed {r.seed}: {r.failure or 'solved, another tree'} "
                  f"({r.robot_s:.0f} s, {r.balance_events} balance, {r.contacts} contacts)")
    print(f"wall time per run          : {sum(r.wall_s for r in runs) / n:.1f} s")


def main(argv: list[str] | None = None) -> int:
    parser = prologue.parser("python -m bench.realism", __doc__)
    parser.add_argument("--realism", default="car", help=f"profile (default %(default)s; {', '.join(PROFILES)})")
    parser.add_argument("--body", default="pybullet", choices=("pybullet", "kinematic"),
                        help="the simulated body (default %(default)s)")
    parser.add_argument("--seeds", type=int, default=20, help="seeds per case (default %(default)s)")
    parser.add_argument("--seed", type=int, action="append", default=[], metavar="SEED",
                        help="only this realism seed (repeatable; replaces --seeds)")
    parser.add_argument("--jobs", type=int, default=1, help="runs at once (default %(default)s)")
    parser.add_argument("--only", action="append", default=[], metavar="CASE",
                        help="only this case (repeatable): " + ", ".join(c.name for c in CASES))
    args = parser.parse_args(argv)
    try:
        parse_realism(args.realism)
    except ValueError as exc:
        parser.error(str(exc))
    if args.seeds < 1 or args.jobs < 1:
        parser.error("--seeds and --jobs must be >= 1")
    if any(seed < 0 for seed in args.seed):
        parser.error("--seed must be >= 0")
    unknown = [name for name in args.only if name not in {c.name for c in CASES}]
    if unknown:
        parser.error(f"--only {unknown[0]}: no such case")
    cases = tuple(c for c in CASES if not args.only or c.name in args.only)
    ideal, runs = measure(realism=args.realism, seeds=args.seed or args.seeds, jobs=args.jobs, cases=cases,
                          body=args.body, on_run=print_run)
    report(args.realism, ideal, runs, body=args.body)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

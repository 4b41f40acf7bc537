"""What the actor system costs over a bare loop, its control round trip, and its throughput.

1. Overhead: the whole system (``launch.py``, PyBullet body, over Zenoh) against a bare
   in-process PyBullet loop on the same maze: the same control steps and rays, replaying the
   controller's wheel commands (``bench.maze1_pybullet``). Ratios of the run's wall time
   (target <= 1.15), of the in-process controller loop and of the whole launch (start-up and
   results included). Interleaved ``--repeat`` times, best of each (the machine may be shared).
2. Control loop: frame -> wheel command round trip, median and p99 (``bench.roundtrip``).
3. Throughput: ``--count`` generated 8x8 mazes with the PyBullet body, one at a time and then
   ``--jobs`` at a time: batch wall time, runs per minute, parallel speed-up (target >= 1.7x
   with 2 jobs on 2 cores).

    python -m bench.overhead [--count 40] [--repeat 3]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from actors.body.robot_model import FREENOVE_4WD
from bench.suite import ROOT, RunSpec, robot_name, run_batch, run_one, suite_mazes

MAZE_1 = ROOT / "mazes" / "maze_1.txt"


def overhead(*, maze: Path, priority: str, repeat: int, out: Path) -> dict[str, Any]:
    """Interleave the bare loop, the in-process controller loop and the whole system; best of each.

    The bare loop and the in-process loop are bench.maze1_pybullet's: the controller's run is
    recorded in process once, then the bare loop replays its wheel commands with sense + apply
    only (the physics and the rays, nothing else). The best of ``repeat`` is taken because the
    machine may be shared.
    """
    from actors.agent.config import apply_overrides, load_config
    from bench.maze1_pybullet import bare_loop, in_process
    from world.geometry import build_world
    from world.maze_file import load_maze

    cfg = apply_overrides(load_config(ROOT / "config.conf"), priority=priority, maze=maze)
    world = build_world(load_maze(cfg.maze_file), corridor_m=cfg.corridor_m, wall_m=cfg.wall_m)
    commands, _, _ = in_process(world, cfg.robot)
    spec = RunSpec(maze=maze, body="pybullet", priority=priority)
    bare, ctl, run, whole, steps = [], [], [], [], set()
    for k in range(repeat):
        bare.append(bare_loop(world, commands)[0])
        ctl.append(in_process(world, cfg.robot)[1])
        row = run_one(spec, out=out / f"system_{k}", robot=robot_name(), store=out / "store.jsonl")
        if not row["solved"]:
            raise RuntimeError(f"the system run on {maze.name} failed: {row['failure']}")
        run.append(row["wall_time_s"])
        whole.append(row["launch_wall_s"])
        steps.add(round(row["robot_time_s"] / FREENOVE_4WD.control_period_s))
        print(f"  repeat {k + 1}/{repeat}: bare loop {bare[-1]:6.2f} s   in-process controller {ctl[-1]:6.2f} s   "
              f"system run {run[-1]:6.2f} s   whole launch {whole[-1]:6.2f} s", flush=True)
    return {"bare_s": min(bare), "ctl_s": min(ctl), "run_s": min(run), "launch_s": min(whole),
            "steps": len(commands), "system_steps": sorted(steps)}


def throughput(*, count: int, jobs: int, priority: str, out: Path) -> dict[str, Any]:
    """The same batch one at a time, then ``jobs`` at a time."""
    mazes = suite_mazes(folder=out / "mazes", shipped=False, sizes=[(8, 8)], seeds=range(1, count + 1))
    specs = [RunSpec(maze=path, width=w, height=h, body="pybullet", priority=priority) for path, w, h in mazes]
    walls, solved = {}, {}
    for n in (1, jobs):
        started = time.monotonic()
        rows = run_batch(specs, out=out / f"jobs_{n}", jobs=n, label=f"{count} runs, {n} at a time")
        walls[n] = time.monotonic() - started
        solved[n] = sum(1 for r in rows if r["solved"])
        for r in rows:
            if not r["solved"]:
                print(f"   {r['run']} ({n} at a time) FAILED: {r['failure']}")
    return {"wall_s": walls, "solved": solved, "speedup": walls[1] / walls[jobs]}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.overhead", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--maze", type=Path, default=MAZE_1, help="maze of the overhead runs (default mazes/maze_1.txt)")
    parser.add_argument("--priority", default="SWEN", help="priority list of every run (default %(default)s)")
    parser.add_argument("--repeat", type=int, default=3, help="overhead runs of each kind (default %(default)s)")
    parser.add_argument("--rtt-count", type=int, default=3000, help="round trips timed (default %(default)s)")
    parser.add_argument("--count", type=int, default=40, help="8x8 mazes of the throughput batch, 0 to skip (default %(default)s)")
    parser.add_argument("--jobs", type=int, default=2, help="parallel runs of the throughput batch (default %(default)s)")
    parser.add_argument("--out", type=Path, default=None, help="folder of the runs (default runs/overhead-<time>/)")
    args = parser.parse_args(argv)
    if args.repeat < 1 or args.count < 0 or args.jobs < 2:
        parser.error("--repeat must be >= 1, --count >= 0 and --jobs >= 2")
    from bench import roundtrip

    out = (args.out or ROOT / "runs" / time.strftime("overhead-%Y%m%d-%H%M%S")).resolve()
    print(f"1. overhead on {args.maze.name}, pybullet body, priority {args.priority}, {args.repeat} repeats", flush=True)
    o = overhead(maze=args.maze.resolve(), priority=args.priority, repeat=args.repeat, out=out / "overhead")
    ratio = o["run_s"] / o["bare_s"]
    print(f"   bare PyBullet loop (sense + apply)  {o['bare_s']:7.2f} s   ({o['steps']} control steps, the system took "
          f"{', '.join(map(str, o['system_steps']))})")
    print(f"   in-process controller + PyBullet    {o['ctl_s']:7.2f} s   ratio {o['ctl_s'] / o['bare_s']:.2f}x")
    print(f"   whole system, the run (run.json)    {o['run_s']:7.2f} s   ratio {ratio:.2f}x   "
          f"(target <= 1.15: {'met' if ratio <= 1.15 else 'NOT met'})")
    print(f"   whole launch (start-up, results)    {o['launch_s']:7.2f} s   ratio {o['launch_s'] / o['bare_s']:.2f}x")
    print(f"\n2. control loop round trip, {args.rtt_count} frames", flush=True)
    roundtrip.main(["--count", str(args.rtt_count)])
    if args.count:
        print(f"\n3. throughput: {args.count} generated 8x8 mazes, pybullet body", flush=True)
        t = throughput(count=args.count, jobs=args.jobs, priority=args.priority, out=out / "throughput")
        for n, wall in t["wall_s"].items():
            print(f"   {n} at a time: {wall:7.1f} s for the batch, {60 * args.count / wall:5.1f} runs/min, "
                  f"{t['solved'][n]}/{args.count} solved")
        print(f"   parallel speed-up with {args.jobs} jobs: {t['speedup']:.2f}x "
              f"(target >= 1.7x: {'met' if t['speedup'] >= 1.7 else 'NOT met'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Scale: wall time and peak memory per run for 8x8, 16x16 and 32x32 mazes, kinematic and pybullet.

Each run is one whole ``launch.py`` on a generated perfect maze, one at a time. The cost that
must stay linear is the run's wall time per cell the robot drove through (distance / pitch):
its ratio 32x32 vs 8x8 should be <= 1.3. Also printed: wall time per control step, the whole
launch's wall time and the peak memory (sum of the RSS of launch and its actors, sampled every
0.1 s). ``--profile BODY`` then runs the largest maze in process (no Zenoh) under cProfile and
prints where the time goes.

    python -m bench.scale [--sizes 8 16 32] [--bodies kinematic pybullet] [--profile kinematic]
"""

from __future__ import annotations

import cProfile
import pstats
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from bridge import prologue
from bench.suite import ROOT, RunSpec, robot_name, run_one, sim_bodies, suite_mazes
from bridge.messages import RunResult



class PeakMemory:
    """A run_one poll: the largest summed RSS of a launch process and all its descendants."""

    def __init__(self) -> None:
        self.peak_bytes = 0

    def __call__(self, proc: subprocess.Popen[bytes]) -> None:
        import psutil

        try:
            root = psutil.Process(proc.pid)
            family = [root, *root.children(recursive=True)]
        except psutil.Error:
            return
        total = 0
        for member in family:
            try:
                total += member.memory_info().rss
            except psutil.Error:
                pass
        self.peak_bytes = max(self.peak_bytes, total)


def measure(*, sizes: list[int], bodies: list[str], seed: int, priority: str, out: Path) -> list[dict[str, Any]]:
    """One whole-system run per (body, size); the results rows plus memory and per-unit costs."""
    from actors.agent.config import load_config
    from world.robot_model import FREENOVE_4WD

    cfg = load_config(ROOT / "config.conf")
    pitch_m = cfg.corridor_m + cfg.wall_m
    mazes = suite_mazes(folder=out / "mazes", shipped=False, sizes=[(n, n) for n in sizes], seeds=[seed])
    rows = []
    for body in bodies:
        for path, width, height in mazes:
            memory = PeakMemory()
            spec = RunSpec(maze=path, width=width, height=height, body=body, priority=priority)
            row = run_one(spec, out=out / "runs" / spec.run_id, robot=robot_name(), store=out / "store.jsonl",
                          timeout_s=3600.0, poll=memory)
            steps = round((row["robot_time_s"] or 0.0) / FREENOVE_4WD.control_period_s)
            cells = (row["distance_m"] or 0.0) / pitch_m
            wall = row["wall_time_s"] or 0.0
            row.update(peak_mb=memory.peak_bytes / 2**20, steps=steps, cells_driven=cells,
                       us_per_step=1e6 * wall / steps if steps else None, ms_per_cell=1e3 * wall / cells if cells else None)
            rows.append(row)
            print(f"  {body:9s} {row['size']:>5s}: {'solved' if row['solved'] else 'FAILED (' + str(row['failure']) + ')'}, "
                  f"run {wall:7.1f} s, launch {row['launch_wall_s']:7.1f} s, peak {row['peak_mb']:6.0f} MB", flush=True)
    return rows


def print_table(rows: list[dict[str, Any]]) -> None:
    def fmt(value: float | None, spec: str) -> str:
        return "-" if value is None else format(value, spec)

    print(f"\n{'body':9s} {'maze':>5s} {'solved':>6s} {'robot s':>8s} {'steps':>7s} {'cells driven':>12s} "
          f"{'run s':>7s} {'launch s':>8s} {'peak MB':>7s} {'us/step':>8s} {'ms/cell':>8s}")
    for r in rows:
        print(f"{r['body']:9s} {r['size']:>5s} {str(r['solved']):>6s} {fmt(r['robot_time_s'], '8.1f')} {r['steps']:7d} "
              f"{r['cells_driven']:12.0f} {r['wall_time_s'] or 0.0:7.1f} {r['launch_wall_s']:8.1f} {r['peak_mb']:7.0f} "
              f"{fmt(r['us_per_step'], '8.0f')} {fmt(r['ms_per_cell'], '8.1f')}")
    for body in dict.fromkeys(r["body"] for r in rows):
        mine = [r for r in rows if r["body"] == body and r["ms_per_cell"]]
        if len(mine) < 2:
            continue
        small, large = min(mine, key=lambda r: r["cells"]), max(mine, key=lambda r: r["cells"])
        ratio = large["ms_per_cell"] / small["ms_per_cell"]
        print(f"{body}: cost per cell driven {large['size']} vs {small['size']}: {ratio:.2f}x "
              f"(per control step {large['us_per_step'] / small['us_per_step']:.2f}x; "
              f"target <= 1.3: {'met' if ratio <= 1.3 else 'NOT met'})")


def bare_run(maze_file: Path, *, body: str, priority: str) -> tuple[RunResult | None, int]:
    """One exploration in this process, no Zenoh (actors.body.lockstep): (result, control steps)."""
    from actors.agent.config import apply_overrides, load_config
    from actors.body.lockstep import run_lockstep
    from actors.body.registry import get_body
    from actors.controller.core import Controller
    from world.geometry import build_world
    from world.maze_file import load_maze

    cfg = apply_overrides(load_config(ROOT / "config.conf"), priority=priority, maze=maze_file)
    world = build_world(load_maze(cfg.maze_file), corridor_m=cfg.corridor_m, wall_m=cfg.wall_m)
    core = get_body(body).make(world=world, noise_sigma_m=0.0, seed=cfg.robot.seed, gui=False)
    steps = 0

    def count(_events: list[Any]) -> None:
        nonlocal steps
        steps += 1

    try:
        return run_lockstep(core, Controller(config=cfg.robot), on_events=count), steps
    finally:
        core.close()


def profile(*, body: str, size: int, seed: int, priority: str, out: Path, top: int = 25) -> None:
    """cProfile of one in-process run of the largest maze."""
    (path, _, _), = suite_mazes(folder=out / "mazes", shipped=False, sizes=[(size, size)], seeds=[seed])
    profiler = cProfile.Profile()
    started = time.perf_counter()
    profiler.enable()
    result, steps = bare_run(path, body=body, priority=priority)
    profiler.disable()
    elapsed = time.perf_counter() - started
    verdict = "no result" if result is None else "solved" if result.solved else result.failure
    print(f"\nprofile: {body} body on {path.stem} in process, {steps} steps, {elapsed:.1f} s under cProfile "
          f"({verdict}); top {top} by own time:")
    pstats.Stats(profiler, stream=sys.stdout).sort_stats("tottime").print_stats(top)


def main(argv: list[str] | None = None) -> int:
    parser = prologue.parser("python -m bench.scale", __doc__)
    parser.add_argument("--sizes", nargs="+", type=int, default=[8, 16, 32], help="square maze sides (default 8 16 32)")
    parser.add_argument("--bodies", nargs="+", choices=sim_bodies(), default=["kinematic", "pybullet"])
    parser.add_argument("--seed", type=int, default=1, help="seed of the generated mazes (default %(default)s)")
    parser.add_argument("--priority", default="SWEN", help="priority list (default %(default)s)")
    parser.add_argument("--profile", choices=sim_bodies(), default=None, help="also profile the largest maze in process")
    parser.add_argument("--out", type=Path, default=None, help="folder of the runs (default runs/scale-<time>/)")
    args = parser.parse_args(argv)
    if any(not 2 <= n <= 64 for n in args.sizes):
        parser.error("--sizes must be 2..64")
    out = (args.out or ROOT / "runs" / time.strftime("scale-%Y%m%d-%H%M%S")).resolve()
    print(f"scale: generated mazes (seed {args.seed}), priority {args.priority}, one whole launch at a time", flush=True)
    rows = measure(sizes=sorted(args.sizes), bodies=args.bodies, seed=args.seed, priority=args.priority, out=out)
    print_table(rows)
    if args.profile:
        profile(body=args.profile, size=max(args.sizes), seed=args.seed, priority=args.priority, out=out)
    return 0


if __name__ == "__main__":
    sys.exit(main())

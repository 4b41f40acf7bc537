"""What the actor system costs over a bare loop, its control round trip, and its throughput.

1. Overhead: ``bench.maze1_pybullet`` (Maze_1 SWEN at the report's settings): the whole system
   (``launch.py``, PyBullet body, over Zenoh) against a bare in-process PyBullet loop with the
   same control steps and rays, replaying the controller's wheel commands; ratio of the run's
   wall time (target <= 1.15), of the best times and as the median of the interleaved pairs
   (``--repeat`` of each; the machine may be shared).
2. Control loop: frame -> wheel command round trip, median and p99 (``bench.roundtrip``).
3. Throughput: ``--count`` generated 8x8 mazes with the PyBullet body, one at a time and then
   ``--jobs`` at a time: batch wall time, runs per minute, parallel speed-up (target >= 1.7x
   with 2 jobs on 2 cores).

    python -m bench.overhead [--count 40] [--repeat 3]
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

from bridge import prologue
from bench.suite import ROOT, RunSpec, run_batch, suite_mazes


def throughput(*, count: int, jobs: int, priority: str, out: Path) -> dict[str, Any]:
    """The same batch one at a time, then ``jobs`` at a time."""
    mazes = suite_mazes(folder=out / "mazes", shipped=False, sizes=[(8, 8)], seeds=range(1, count + 1))
    specs = [RunSpec(maze=path, width=w, height=h, body="pybullet", priority=priority) for path, w, h in mazes]
    walls, solved = {}, {}
    for n in (1, jobs):
        started = time.monotonic()
        rows = run_batch(specs, out=out / f"jobs_{n}", jobs=n, label=f"{count} runs, {n} at a time",
                         warm=False)
        walls[n] = time.monotonic() - started
        solved[n] = sum(1 for r in rows if r["solved"])
        for r in rows:
            if not r["solved"]:
                print(f"   {r['run']} ({n} at a time) FAILED: {r['failure']}")
    return {"wall_s": walls, "solved": solved, "speedup": walls[1] / walls[jobs]}


def main(argv: list[str] | None = None) -> int:
    parser = prologue.parser("python -m bench.overhead", __doc__)
    parser.add_argument("--priority", default="SWEN", help="priority list of the throughput runs (default %(default)s)")
    parser.add_argument("--repeat", type=int, default=3, help="overhead runs of each kind (default %(default)s)")
    parser.add_argument("--rtt-count", type=int, default=3000, help="round trips timed (default %(default)s)")
    parser.add_argument("--count", type=int, default=40, help="8x8 mazes of the throughput batch, 0 to skip (default %(default)s)")
    parser.add_argument("--jobs", type=int, default=2, help="parallel runs of the throughput batch (default %(default)s)")
    parser.add_argument("--out", type=Path, default=None, help="folder of the runs (default runs/overhead-<time>/)")
    args = parser.parse_args(argv)
    if args.repeat < 1 or args.count < 0 or args.jobs < 2:
        parser.error("--repeat must be >= 1, --count >= 0 and --jobs >= 2")
    from bench import maze1_pybullet, roundtrip

    out = (args.out or ROOT / "runs" / time.strftime("overhead-%Y%m%d-%H%M%S")).resolve()
    print(f"1. overhead: Maze_1 SWEN at the report's settings, pybullet body, {args.repeat} repeats "
          "(bench.maze1_pybullet)", flush=True)
    maze1_pybullet.report(maze1_pybullet.measure(repeat=args.repeat))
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

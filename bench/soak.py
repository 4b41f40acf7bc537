"""Soak: many consecutive runs of a maze on one warm Robot, watching memory and file descriptors.

``python -m bench.soak [--runs 30] [--maze mazes/maze_1.txt] [--body kinematic] [--no-draw]``
runs the maze ``--runs`` times on one ``metalphoenix.Robot``: the same logger, body, controller
and agent processes, and the Robot's hub and supervisor in this process, live through every run,
so whatever a run leaks in any of them piles up. Of each it reads the peak resident memory
(RSS) during each run and the open file descriptors at its end (sockets and Zenoh's per-link
shared-memory segments apart). It prints one line per run (solved, wall time, RSS, fds and
sockets per process) and, per process and figure, the trend: the median of the last five runs
over the median of the five after the warm-up (the first five runs). Exit status 1 if a run was
not solved or its tree and route differ from the first run's, a trend exceeds --limit, an actor
outlived the Robot, or Zenoh segments were left in /dev/shm.
"""

from __future__ import annotations

import os
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import psutil

from bridge import prologue
from metalphoenix import BadInput, ExploreResult, Robot

ROOT = Path(__file__).resolve().parents[1]
NAMES = ("robot", "logger", "body", "controller", "agent")
"""The processes watched: "robot" is the one running the Robot (its hub and supervisor)."""
METRICS = ("rss_mb", "fds", "sockets")


@dataclass(kw_only=True)
class RunFigures:
    """One run: its result and, per process name, its peak memory and its descriptors at the end."""

    result: ExploreResult
    wall_s: float
    rss_mb: dict[str, float] = field(default_factory=dict)
    fds: dict[str, int] = field(default_factory=dict)
    """Open descriptors that are neither sockets nor Zenoh link segments (files, pipes, event fds)."""
    sockets: dict[str, int] = field(default_factory=dict)
    """Sockets and Zenoh link segments: the links of the robot's sessions, open once for all runs."""


@dataclass(kw_only=True)
class Soak:
    """The runs of one Robot and what its close left on the machine."""

    runs: list[RunFigures] = field(default_factory=list)
    left_behind: list[str] = field(default_factory=list)
    """The actors still running once the Robot is closed."""
    segments: set[str] = field(default_factory=set)
    """The Zenoh shared-memory segments (/dev/shm/*.zenoh) the processes mapped that did not exist
    before the Robot started (they would also map those killed processes of other programs left)."""

    @property
    def segments_left(self) -> list[str]:
        """The segments of the Robot's processes still in /dev/shm after its close."""
        return sorted(path for path in self.segments if os.path.exists(path))


def _peak_rss_mb(pid: int) -> float:
    """The largest resident memory of pid in MB since its last _reset_peak (VmHWM)."""
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    raise ValueError(f"/proc/{pid}/status has no VmHWM")


def _reset_peak(pid: int) -> None:
    """Start pid's peak resident memory afresh from its current one (Linux clear_refs, 5)."""
    with open(f"/proc/{pid}/clear_refs", "w") as f:
        f.write("5")


def _descriptors(pid: int, segments: set[str]) -> tuple[int, int, int]:
    """(sockets, Zenoh link segments, other descriptors) open in process pid (Linux /proc); adds
    the segments' paths to ``segments``.

    With shared memory on (it is off: bridge.session), Zenoh maps one or two /dev/shm/*.zenoh
    segments per peer link; like the sockets, their number follows the links, so both are counted
    apart from the other descriptors."""
    sockets = links = other = 0
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue  # closed meanwhile
        if target.startswith("socket:"):
            sockets += 1
        elif target.startswith("/dev/shm/") and target.endswith(".zenoh"):
            links += 1
            segments.add(target)
        else:
            other += 1
    return sockets, links, other


def soak(*, runs: int, maze: Path, body: str, folder: Path, draw: bool = True,
         each: Callable[[int, RunFigures], None] | None = None) -> Soak:
    """``runs`` runs of maze on one Robot, each into its own folder under folder, all sharing one
    run store (each run appends its record and the next reads the store back); each(k, figures)
    is told of each run as it ends.

    Each process's memory is its peak during the run, the kernel's high-water mark of its
    resident memory (VmHWM) started afresh as the run starts: exact, with no sampler thread to
    contend with the Robot's hub in this process; a leak raises every later run's peak, whereas
    the memory at rest between runs moves by tens of MB with whether the allocator has handed
    the previous drawing's buffers back yet. Descriptors are counted at the run's end, when the
    actors wait for the next one: one a run leaves open is still open then.
    """
    before = {str(path) for path in Path("/dev/shm").glob("*.zenoh")}
    found = Soak()
    with Robot(body=body, out=folder / "robot") as robot:
        pids = {"robot": os.getpid(), **robot.pids}
        actors = [psutil.Process(pid) for name, pid in pids.items() if name != "robot"]
        for k in range(runs):
            for pid in pids.values():
                _reset_peak(pid)
            start = time.monotonic()
            result = robot.explore(maze=maze, out=folder / f"run{k + 1}", store=folder / "store.jsonl", draw=draw)
            figures = RunFigures(result=result, wall_s=time.monotonic() - start)
            for name, pid in pids.items():
                sockets, links, fds = _descriptors(pid, found.segments)
                figures.rss_mb[name] = _peak_rss_mb(pid)
                figures.fds[name] = fds
                figures.sockets[name] = sockets + links
            found.runs.append(figures)
            if each is not None:
                each(k, figures)
    found.segments -= before
    found.left_behind = sorted(" ".join(p.cmdline()[1:3]) for p in actors if _running(p))
    return found


def _running(proc: psutil.Process) -> bool:
    try:
        return bool(proc.is_running() and proc.status() != psutil.STATUS_ZOMBIE)
    except psutil.NoSuchProcess:
        return False


WARM_UP = 5
"""The first runs of a fresh Robot, shown but not judged: the first drawing imports matplotlib,
and over the next few the agent's allocator grows to the working size of a drawing made beside
a run (its peak then stays flat, give or take one drawing's buffers)."""


def growth(runs: list[RunFigures], metric: str, name: str, *, window: int = 5,
           warm_up: int = WARM_UP) -> tuple[float, float]:
    """(trend, largest): the median of the last ``window`` runs and the largest run after the
    warm-up, each relative to the median of the ``window`` runs that follow the warm-up (0.1 =
    10 %). The medians keep one run's noise (one drawing's buffers overlapping a run or not, a
    collection done or not) from counting as a drift."""
    values = [v for v in (getattr(r, metric).get(name) for r in runs) if v is not None][warm_up:]
    if len(values) < 2:
        return 0.0, 0.0
    window = max(1, min(window, len(values) // 2))
    early = statistics.median(values[:window])
    return statistics.median(values[-window:]) / early - 1.0, max(values[window:]) / early - 1.0


def same_route(a: ExploreResult, b: ExploreResult) -> bool:
    """Whether two runs built the same tree along the same route."""
    return (a.tree_dict, a.number_of_nodes, a.number_of_dead_end, a.trajectory) == (
        b.tree_dict, b.number_of_nodes, b.number_of_dead_end, b.trajectory)


def _line(k: int, fig: RunFigures) -> None:
    cells = "  ".join(f"{n} {fig.rss_mb[n]:5.1f} MB/{fig.fds[n]:2d} fd/{fig.sockets[n]:2d} so" for n in NAMES)
    print(f"run {k + 1:2d}: {'solved' if fig.result.solved else 'FAILED'} {fig.wall_s:4.1f} s  {cells}", flush=True)


def main(argv: list[str] | None = None) -> int:
    parser = prologue.parser("python -m bench.soak", __doc__)
    parser.add_argument("--runs", type=int, default=30)
    parser.add_argument("--maze", type=Path, default=ROOT / "mazes" / "maze_1.txt")
    parser.add_argument("--body", default="kinematic")
    parser.add_argument("--no-draw", dest="draw", action="store_false", help="no tree.png nor trajectory.png")
    parser.add_argument("--limit", type=float, default=0.10, help="largest growth allowed (default %(default)s)")
    args = parser.parse_args(argv)
    if args.runs < 1:
        parser.error(f"--runs {args.runs}: at least one run")
    with tempfile.TemporaryDirectory(prefix="mp-soak-") as tmp:
        try:
            found = soak(runs=args.runs, maze=args.maze, body=args.body, folder=Path(tmp), draw=args.draw, each=_line)
        except BadInput as exc:
            parser.error(str(exc))
    runs = found.runs
    print(f"\n{len(runs)} runs on one robot, wall time median {statistics.median(r.wall_s for r in runs):.1f} s")
    worst = 0.0
    for name in NAMES:
        cells = []
        for metric, unit in zip(METRICS, ("MB RSS", "other fds", "sockets")):
            trend, largest = growth(runs, metric, name)
            worst = max(worst, trend)
            cells.append(f"{getattr(runs[0], metric)[name]:6.4g} {unit} run 1, trend {trend:+6.1%} (largest run {largest:+6.1%})")
        print(f"{name:10s} " + "; ".join(cells))
    failed = [k + 1 for k, r in enumerate(runs) if not r.result.solved or not same_route(r.result, runs[0].result)]
    left = found.segments_left
    ok = not failed and not found.left_behind and not left and worst <= args.limit
    print(f"{'PASS' if ok else 'FAIL'}: runs failed or off the first run's route {failed or 'none'}, "
          f"actors left behind {found.left_behind or 'none'}, Zenoh segments left in /dev/shm {len(left)}, "
          f"largest trend {worst:+.1%} (limit {args.limit:.0%})")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

"""``mp-bench``: run a maze suite over bodies, priority lists and intelligence levels, in parallel.

The suite is the shipped ``mazes/*.txt`` plus ``--count`` generated perfect mazes of each
``--sizes`` (seeds ``--first-seed`` on), written to a temporary folder. Each of the ``--jobs``
runs at a time is a warm ``metalphoenix.Robot`` (its actors started once, with its own robot name
and its own free loopback hub) that runs combination after combination; ``--cold`` makes every
combination its own ``launch.py`` process instead. Jobs share nothing but the CPU and the suite's
own run store (``store.jsonl``: intelligence high
learns from the suite's solved runs, never from the user's ``runs/store.jsonl``; its runs go
last). Writes ``results.csv`` and ``results.json`` (one row per run), ``summary.png`` (success
rate and distance ÷ shortest path per strategy and maze size) and each run's own folder under
``runs/``; prints a summary table. A warm run's drawings are made while the next run goes on
(``--no-draw``: none).

    mp-bench --sizes 8x8 16x16 --count 5 --bodies kinematic pybullet --priorities SWEN NWES --jobs 2
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import itertools
import json
import os
import signal
import subprocess
import sys
import tempfile
import queue
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from actors.agent.results import read_run_json
from bridge import prologue
from bridge.session import free_loopback_endpoint

if TYPE_CHECKING:
    from metalphoenix.robot import Robot

ROOT = Path(__file__).resolve().parents[1]
LAUNCH = ROOT / "launch.py"
SHIPPED = ROOT / "mazes"
COLUMNS: tuple[str, ...] = (
    "run", "maze", "size", "cells", "body", "priority", "intelligence", "exit_status", "solved", "failure",
    "nodes", "dead_ends", "distance_m", "shortest_path_m", "distance_ratio", "rotations", "balance_events",
    "collisions", "robot_time_s", "wall_time_s", "launch_wall_s", "real_time_factor",
)
"""The columns of results.csv, in order. wall_time_s is the run itself (agent's start to result);
launch_wall_s the whole launch process (start-up, drawing and shutdown included), or on a warm
robot the whole ``Robot.explore`` (the new world, the run and run.json)."""
STOP_GRACE_S = 10.0
_PORT_RETRIES = 3
_ports_lock = threading.Lock()
_ports_given: set[str] = set()
_robot_numbers = itertools.count()


@dataclass(frozen=True, kw_only=True)
class RunSpec:
    """One run of the suite: a maze file explored by a body with a strategy."""

    maze: Path
    body: str
    priority: str
    intelligence: str = "low"
    width: int = 0
    height: int = 0
    speed: float | None = None
    """Wheel speed override, rad/s (None: the config's)."""

    @property
    def run_id(self) -> str:
        return f"{self.maze.stem}_{self.body}_{self.priority}_{self.intelligence}"


Poll = Callable[[subprocess.Popen[bytes]], None]
"""Called every 0.1 s while a run's launch process lives (e.g. to sample its memory)."""


def fresh_endpoint() -> str:
    """A free loopback endpoint never handed out before in this process (parallel runs)."""
    with _ports_lock:
        while True:
            endpoint = free_loopback_endpoint()
            if endpoint not in _ports_given:
                _ports_given.add(endpoint)
                return endpoint


def robot_name() -> str:
    """A robot name never used before by this process (its keys are its own)."""
    return f"bench{os.getpid()}_{next(_robot_numbers)}"


def run_one(spec: RunSpec, *, out: Path, robot: str, store: Path, timeout_s: float = 1800.0,
            poll: Poll | None = None) -> dict[str, Any]:
    """Run ``launch.py`` once for spec into ``out`` and return its results row (COLUMNS).

    ``store`` is the run store (intelligence high learns from it; solved runs are added), so
    that benchmarks never touch the user's runs/store.jsonl. A hub port taken meanwhile by
    someone else (launch exits 2 saying so) is retried on another.
    """
    out.mkdir(parents=True, exist_ok=True)
    argv = [sys.executable, str(LAUNCH), "--body", spec.body, "--maze", str(spec.maze), "--priority", spec.priority,
            "--intelligence", spec.intelligence, "--robot", robot, "--store", str(store), "--out", str(out)]
    if spec.speed is not None:
        argv += ["--speed", f"{spec.speed:g}"]
    for _ in range(_PORT_RETRIES):
        started = time.monotonic()
        with open(out / "launch.txt", "wb") as console:
            proc = subprocess.Popen([*argv, "--listen", fresh_endpoint()], cwd=ROOT, stdout=console,
                                    stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
            status = _wait(proc, timeout_s=timeout_s, poll=poll)
        launch_wall_s = time.monotonic() - started
        if not (status == 2 and "cannot open a Zenoh session" in (out / "launch.txt").read_text(errors="replace")):
            break
    return row_of(spec, out=out, status=status, launch_wall_s=launch_wall_s, timeout_s=timeout_s)


def _wait(proc: subprocess.Popen[bytes], *, timeout_s: float, poll: Poll | None) -> int | None:
    """The exit status, or None when the run outlived timeout_s (then it is stopped)."""
    deadline = time.monotonic() + timeout_s
    while proc.poll() is None:
        if time.monotonic() > deadline:
            proc.send_signal(signal.SIGTERM)  # launch stops its actors in order and writes run.json
            try:
                proc.wait(STOP_GRACE_S)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
            return None
        if poll is not None:
            poll(proc)
        try:
            proc.wait(0.1)
        except subprocess.TimeoutExpired:
            pass
    return proc.returncode


def row_of(spec: RunSpec, *, out: Path, status: int | None, launch_wall_s: float, timeout_s: float) -> dict[str, Any]:
    """A results row from the run's run.json (or from launch's last words if there is none)."""
    row: dict[str, Any] = dict.fromkeys(COLUMNS)
    row.update(run=out.name, maze=spec.maze.stem, size=f"{spec.width}x{spec.height}", cells=spec.width * spec.height,
               body=spec.body, priority=spec.priority, intelligence=spec.intelligence, exit_status=status,
               solved=False, launch_wall_s=round(launch_wall_s, 3))
    record_path = out / "run.json"
    if not record_path.exists():
        lines = (out / "launch.txt").read_text(errors="replace").strip().splitlines() if (out / "launch.txt").exists() else []
        row["failure"] = f"timed out after {timeout_s:g} s" if status is None else (lines[-1] if lines else f"exit status {status}")
        return row
    record = read_run_json(record_path)
    distance, shortest = record.distance_m, record.shortest_path_m
    robot_s, wall_s = record.sim_time_s, record.wall_time_s
    row.update(
        solved=record.solved and status is not None,
        failure=record.failure if status is not None else f"timed out after {timeout_s:g} s",
        nodes=record.number_of_nodes, dead_ends=record.number_of_dead_end, distance_m=distance,
        shortest_path_m=shortest, distance_ratio=round(distance / shortest, 4) if distance and shortest else None,
        rotations=record.rotations, balance_events=record.balance_events, collisions=record.collisions,
        robot_time_s=robot_s, wall_time_s=wall_s,
        real_time_factor=round(robot_s / wall_s, 2) if robot_s and wall_s else None,
    )
    return row


class WarmJobs:
    """One warm robot per job and body kind, lent to one run at a time (``lend``)."""

    def __init__(self, *, jobs: int, out: Path) -> None:
        """out: the batch's folder; each robot's own logs (before and between its runs) go to
        ``out/robots/<job>_<body>``."""
        self._slots: queue.Queue[tuple[int, dict[str, Robot]]] = queue.Queue()
        for job in range(jobs):
            self._slots.put((job, {}))
        self._all: list[dict[str, Robot]] = []
        self._out = out

    @contextlib.contextmanager
    def lend(self, body: str) -> Iterator[Robot]:
        """A running robot of body, for the runs of one job; a robot whose actors stopped is
        replaced by a new one."""
        from metalphoenix.robot import Robot

        job, slot = self._slots.get()
        try:
            robot = slot.get(body)
            if robot is None or not robot.running:
                if robot is not None:
                    robot.close()
                started = robot_name()
                robot = slot[body] = Robot(body=body, robot=started, listen=(fresh_endpoint(),),
                                           out=self._out / "robots" / f"{job}_{body}_{started}",
                                           report=lambda _message: None)
                robot.start()
                if slot not in self._all:
                    self._all.append(slot)
            yield robot
        finally:
            self._slots.put((job, slot))

    def close(self) -> None:
        for slot in self._all:
            for robot in slot.values():
                robot.close()


def run_warm(spec: RunSpec, *, robots: WarmJobs, out: Path, store: Path, draw: bool = True) -> dict[str, Any]:
    """Run spec on a warm robot of its body into out; its results row (COLUMNS)."""
    from metalphoenix.robot import RobotStopped
    from metalphoenix.result import BadInput

    started = time.monotonic()
    try:
        with robots.lend(spec.body) as robot:
            result = robot.explore(maze=spec.maze, priority=spec.priority, intelligence=spec.intelligence,
                                   speed=spec.speed, store=store, out=out, draw=draw)
        status: int | None = result.exit_status
    except (RobotStopped, BadInput) as exc:
        out.mkdir(parents=True, exist_ok=True)
        (out / "launch.txt").write_text(f"mp-bench: {exc}\n")
        status = 1
    return row_of(spec, out=out, status=status, launch_wall_s=time.monotonic() - started, timeout_s=0.0)


def run_batch(specs: Sequence[RunSpec], *, out: Path, jobs: int, timeout_s: float = 1800.0,
              label: str = "runs", warm: bool = True, draw: bool = True) -> list[dict[str, Any]]:
    """Run every spec (``jobs`` at a time) into ``out/runs/<run>``; the rows in spec order.

    warm: each job is a warm robot (one per body kind) running spec after spec, its drawings
    made while the next run goes on (draw=False: none); else every spec is its own launch,
    stopped after timeout_s. The runs share the store ``out/store.jsonl``. Runs of
    intelligence high go last, so that they learn from every other solved run of the batch.
    """
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    dirs = _run_dirs(specs, out / "runs")
    rows: list[dict[str, Any] | None] = [None] * len(specs)
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
               TextColumn("{task.fields[last]}"))
    phases = [[k for k, s in enumerate(specs) if (s.intelligence == "high") == high] for high in (False, True)]
    robots = WarmJobs(jobs=jobs, out=out)

    def one(k: int) -> dict[str, Any]:
        if warm:
            return run_warm(specs[k], robots=robots, out=dirs[k], store=out / "store.jsonl", draw=draw)
        return run_one(specs[k], out=dirs[k], robot=robot_name(), store=out / "store.jsonl", timeout_s=timeout_s)

    try:
        with Progress(*columns, transient=False) as bar, ThreadPoolExecutor(max_workers=jobs) as pool:
            task = bar.add_task(label, total=len(specs), last="")
            for phase in phases:
                futures = {pool.submit(one, k): k for k in phase}
                for future in as_completed(futures):
                    k = futures[future]
                    rows[k] = row = future.result()
                    bar.update(task, advance=1, last=f"{row['run']}: {'solved' if row['solved'] else 'FAILED'}")
    finally:
        robots.close()
    return [row for row in rows if row is not None]


def _run_dirs(specs: Sequence[RunSpec], base: Path) -> list[Path]:
    """One folder per spec, named after it; repeats get a suffix."""
    seen: dict[str, int] = {}
    dirs = []
    for spec in specs:
        k = seen[spec.run_id] = seen.get(spec.run_id, 0) + 1
        dirs.append(base / (spec.run_id if k == 1 else f"{spec.run_id}_{k}"))
    return dirs


def suite_mazes(*, folder: Path, shipped: bool, sizes: Iterable[tuple[int, int]], seeds: Iterable[int]) -> list[tuple[Path, int, int]]:
    """(file, width, height) of the shipped mazes and of generated ones written to folder."""
    from world.generator import generate_maze
    from world.maze_file import format_maze, load_maze

    mazes = []
    if shipped:
        for path in sorted(SHIPPED.glob("*.txt")):
            maze = load_maze(path)
            mazes.append((path, maze.width, maze.height))
    folder.mkdir(parents=True, exist_ok=True)
    seeds = list(seeds)
    for width, height in sizes:
        for seed in seeds:
            maze = generate_maze(width=width, height=height, seed=seed)
            path = folder / f"{maze.name}.txt"
            path.write_text(format_maze(maze))
            mazes.append((path, width, height))
    return mazes


def write_results(rows: Sequence[dict[str, Any]], out: Path) -> None:
    """results.csv and results.json."""
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "results.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    (out / "results.json").write_text(json.dumps(list(rows), indent=2) + "\n")


def summarize(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per strategy and maze size: runs, success rate, mean distance ratio of the solved runs, means."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for row in rows:
        key = (f"{row['body']} {row['priority']} {row['intelligence']}", row["size"])
        groups.setdefault(key, []).append(row)

    def mean(values: list[Any]) -> float | None:
        values = [v for v in values if v is not None]
        return sum(values) / len(values) if values else None

    out = []
    for (strategy, size), group in sorted(groups.items(), key=lambda kv: (kv[0][0], _cells(kv[0][1]))):
        solved = [r for r in group if r["solved"]]
        out.append({
            "strategy": strategy, "size": size, "runs": len(group), "success_rate": len(solved) / len(group),
            "distance_ratio": mean([r["distance_ratio"] for r in solved]), "nodes": mean([r["nodes"] for r in solved]),
            "robot_time_s": mean([r["robot_time_s"] for r in group]), "wall_time_s": mean([r["wall_time_s"] for r in group]),
            "real_time_factor": mean([r["real_time_factor"] for r in group]),
        })
    return out


def _cells(size: str) -> int:
    width, height = (int(v) for v in size.split("x"))
    return width * height


def print_summary(summary: Sequence[dict[str, Any]], *, wall_s: float, jobs: int) -> None:
    """The summary table on stdout."""
    from rich.console import Console
    from rich.table import Table

    def fmt(value: float | None, spec: str) -> str:
        return "-" if value is None else format(value, spec)

    table = Table(title=f"mp-bench: {sum(s['runs'] for s in summary)} runs in {wall_s:.1f} s wall ({jobs} at a time)")
    for name in ("strategy", "size", "runs", "solved", "distance / shortest", "nodes", "robot time s", "wall s", "x real time"):
        table.add_column(name, justify="left" if name == "strategy" else "right")
    for s in summary:
        table.add_row(s["strategy"], s["size"], str(s["runs"]), f"{s['success_rate']:.0%}", fmt(s["distance_ratio"], ".2f"),
                      fmt(s["nodes"], ".1f"), fmt(s["robot_time_s"], ".1f"), fmt(s["wall_time_s"], ".2f"),
                      fmt(s["real_time_factor"], ".1f"))
    Console(width=140).print(table)


def plot_summary(summary: Sequence[dict[str, Any]], path: Path) -> None:
    """summary.png: success rate and mean distance ratio, one bar group per maze size, one bar per strategy."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sizes = sorted({s["size"] for s in summary}, key=_cells)
    strategies = sorted({s["strategy"] for s in summary})
    cell = {(s["strategy"], s["size"]): s for s in summary}
    fig, axes = plt.subplots(1, 2, figsize=(max(9.0, 1.6 * len(sizes) * max(1, len(strategies)) ** 0.5 + 4), 4.6))
    width = 0.8 / max(1, len(strategies))
    for k, strategy in enumerate(strategies):
        xs = [i + (k - (len(strategies) - 1) / 2) * width for i in range(len(sizes))]
        for ax, key in zip(axes, ("success_rate", "distance_ratio")):
            values = [(cell.get((strategy, size)) or {}).get(key) for size in sizes]
            ax.bar(xs, [v if v is not None else 0.0 for v in values], width, label=strategy)
    for ax, title in zip(axes, ("success rate", "distance ÷ shortest path (solved runs)")):
        ax.set_xticks(range(len(sizes)), sizes)
        ax.set_xlabel("maze size")
        ax.set_title(title)
    axes[0].set_ylim(0, 1.05)
    axes[1].axhline(1.0, color="grey", lw=0.8, ls="--")
    handles, labels = axes[0].get_legend_handles_labels()
    rows = -(-len(strategies) // 4)
    fig.legend(handles, labels, loc="lower center", ncol=min(4, len(strategies)), fontsize="small", frameon=False)
    fig.tight_layout(rect=(0.0, 0.06 * rows, 1.0, 1.0))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _size(text: str) -> tuple[int, int]:
    try:
        width, height = (int(part) for part in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size {text!r} is not WxH, e.g. 8x8") from None
    if not (1 <= width <= 64 and 1 <= height <= 64):
        raise argparse.ArgumentTypeError(f"size {text!r}: each side must be 1..64")
    return width, height


def _priority(text: str) -> str:
    from actors.agent.config import ConfigError, parse_priority

    try:
        return "".join(name[0] for name in parse_priority(text))
    except ConfigError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def sim_bodies() -> list[str]:
    """The body kinds that run in lockstep (simulations): those a benchmark can time."""
    from actors.body.registry import body_kinds, get_body

    return [kind for kind in body_kinds() if get_body(kind).lockstep]


def build_parser() -> argparse.ArgumentParser:
    parser = prologue.parser("mp-bench", __doc__)
    parser.add_argument("--shipped", action=argparse.BooleanOptionalAction, default=True, help="include mazes/*.txt (default: yes)")
    parser.add_argument("--sizes", nargs="*", type=_size, default=[(8, 8)], metavar="WxH", help="generated maze sizes (default 8x8)")
    parser.add_argument("--count", type=int, default=5, help="generated mazes per size (default %(default)s)")
    parser.add_argument("--first-seed", type=int, default=1, help="seed of the first generated maze (default %(default)s)")
    parser.add_argument("--bodies", nargs="+", choices=sim_bodies(), default=["kinematic"], help="body kinds (default kinematic)")
    parser.add_argument("--priorities", nargs="+", type=_priority, default=["NWES"], metavar="LIST",
                        help="priority lists, e.g. SWEN NWES (default NWES)")
    parser.add_argument("--intelligence", nargs="+", choices=("low", "mid", "high"), default=["low"], help="intelligence levels (default low)")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="runs at a time (default: the CPU count)")
    parser.add_argument("--timeout", type=float, default=1800.0,
                        help="seconds before a --cold run is stopped (default %(default)s)")
    parser.add_argument("--cold", action="store_true",
                        help="every run its own launch.py process (default: each job a warm robot, run after run)")
    parser.add_argument("--no-draw", dest="draw", action="store_false",
                        help="warm robots draw no tree.png or trajectory.png")
    parser.add_argument("--out", type=Path, default=None, help="results folder (default runs/bench-<time>/)")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the suite; 0 when every run ended (solved or not), 2 on bad options."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.count < 0 or args.jobs < 1 or args.timeout <= 0:
        parser.error("--count must be >= 0, --jobs >= 1 and --timeout > 0")
    out = (args.out or ROOT / "runs" / time.strftime("bench-%Y%m%d-%H%M%S")).resolve()
    with tempfile.TemporaryDirectory(prefix="mp-bench-") as tmp:
        mazes = suite_mazes(folder=Path(tmp), shipped=args.shipped, sizes=args.sizes,
                            seeds=range(args.first_seed, args.first_seed + args.count))
        specs = [RunSpec(maze=path, width=w, height=h, body=body, priority=priority, intelligence=intelligence)
                 for (path, w, h), body, priority, intelligence
                 in itertools.product(mazes, args.bodies, args.priorities, args.intelligence)]
        if not specs:
            parser.error("the suite is empty: no shipped mazes and --count 0")
        started = time.monotonic()
        rows = run_batch(specs, out=out, jobs=args.jobs, timeout_s=args.timeout, label="mp-bench", warm=not args.cold,
                         draw=args.draw)
        wall_s = time.monotonic() - started
    write_results(rows, out)
    summary = summarize(rows)
    plot_summary(summary, out / "summary.png")
    print_summary(summary, wall_s=wall_s, jobs=args.jobs)
    print(f"results: {out}/ (results.csv, results.json, summary.png, runs/)")
    return 0


if __name__ == "__main__":
    sys.exit(main())

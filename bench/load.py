"""Load: the same runs on a quiet machine and beside CPU-bound processes, compared.

``python -m bench.load --hogs 4`` runs, first quiet and then beside ``--hogs`` processes that
spin at normal priority (``while True: pass``), the report's two Maze_1 runs (SWEN at speed 10,
NWES at speed 8) on the kinematic and the PyBullet body, and three generated 8x8 mazes on the
kinematic body, each one ``launch.py`` with its own --out. It prints per run whether it was
solved, its exit status, whether its tree is the quiet run's (run.json ``tree_dict``), the
failure, the launch wall time quiet and loaded and their ratio, then the counts: solved, trees
equal, false verdicts (runs that ended with an actor "hung" or "died" though none was). With
``--hogs 0`` the second pass is a repeat on the quiet machine: its ratios are the noise.

``--fault`` adds a fault check per pass: the controller is stopped (SIGSTOP) 2 s after it came
alive, and the time until launch names it is printed. ``--suite`` adds ``mp-bench --jobs 4``
over 12 generated mazes per pass, with its solved and exit-status counts. ``--quick`` runs
Maze_1 SWEN on the kinematic body only. Every run is stopped after ``--timeout`` s; the hogs
are killed at the end whatever happens (and end themselves if this process dies).

    python -m bench.load --hogs 4 --fault --suite
"""

from __future__ import annotations

import collections
import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import psutil

from actors.agent.results import read_run_json
from bridge import prologue
from bench.suite import LAUNCH, ROOT, RunSpec, robot_name, run_one, suite_mazes

MAZE_1 = ROOT / "mazes" / "maze_1.txt"
HOG = "import os\nparent = os.getppid()\nwhile os.getppid() == parent:\n    for _ in range(1_000_000): pass\n"
"""``while True: pass`` that ends when its parent is gone (checked every few ms of spinning)."""
FALSE_VERDICTS = (" hung (", " died (", " lost (", " silent (")
"""Failure reasons that blame an actor: false under load, where no actor hung or died."""
FAULT_AFTER_S = 2.0
SUITE_RUNS = 12


@dataclass(frozen=True, kw_only=True)
class Run:
    """One run of the harness: a name for the table and what mp-bench's run_one needs."""

    name: str
    spec: RunSpec


def runs(*, quick: bool, folder: Path) -> list[Run]:
    """The runs of a pass: the published Maze_1 runs on both bodies and three generated mazes."""
    published = [("SWEN", 10.0), ("NWES", 8.0)]
    bodies = ["kinematic"] if quick else ["kinematic", "pybullet"]
    out = [Run(name=f"maze_1 {priority} {body}", spec=RunSpec(maze=MAZE_1, body=body, priority=priority, speed=speed))
           for priority, speed in (published[:1] if quick else published) for body in bodies]
    if not quick:
        for path, width, height in suite_mazes(folder=folder, shipped=False, sizes=[(8, 8)], seeds=range(1, 4)):
            out.append(Run(name=f"{path.stem} NWES kinematic",
                           spec=RunSpec(maze=path, body="kinematic", priority="NWES", width=width, height=height)))
    return out


@contextmanager
def hogs(count: int) -> Iterator[list[subprocess.Popen[bytes]]]:
    """count CPU-bound processes at normal priority, killed when the block ends whatever happens."""
    procs: list[subprocess.Popen[bytes]] = []
    try:
        for _ in range(count):
            procs.append(subprocess.Popen([sys.executable, "-c", HOG], stdin=subprocess.DEVNULL))
        time.sleep(0.5 if count else 0.0)  # spinning before the first run starts
        yield procs
    finally:
        for proc in procs:
            proc.kill()
        for proc in procs:
            proc.wait()


def tree_of(out: Path) -> dict[str, dict[str, str]] | None:
    """The run's tree_dict, None without a run.json."""
    try:
        return read_run_json(out / "run.json").tree_dict
    except (OSError, ValueError):
        return None


def run_pass(plan: list[Run], *, out: Path, timeout_s: float) -> list[dict[str, Any]]:
    """Every run of plan, one at a time; a results row each (bench.suite's COLUMNS, plus its tree)."""
    rows = []
    for run in plan:
        folder = out / run.name.replace(" ", "_")
        row = run_one(run.spec, out=folder, robot=robot_name(), store=out / "store.jsonl", timeout_s=timeout_s)
        row.update(name=run.name, tree=tree_of(folder))
        rows.append(row)
        print(f"  {run.name}: {verdict(row)} in {row['launch_wall_s']:.1f} s", file=sys.stderr, flush=True)
    return rows


def verdict(row: dict[str, Any]) -> str:
    if row["exit_status"] is None:
        return "timeout"
    return "solved" if row["solved"] else "FAILED"


def is_false_verdict(row: dict[str, Any]) -> bool:
    return any(word in (row["failure"] or "") for word in FALSE_VERDICTS)


def controller_of(launch: psutil.Process) -> psutil.Process | None:
    """launch's controller actor process, None while it has none."""
    for child in launch.children():
        try:
            if "actors.controller" in " ".join(child.cmdline()):
                return child
        except psutil.NoSuchProcess:
            continue
    return None


def last_words(said: list[tuple[float, str]]) -> str:
    return said[0][1] if said else "launch said nothing"


def fault_check(*, out: Path, timeout_s: float) -> str:
    """Stop the controller 2 s after it came alive; how long until launch names it, in one line."""
    maze = next(path for path, _, _ in suite_mazes(folder=out / "mazes", shipped=False, sizes=[(16, 16)], seeds=[1]))
    argv = [sys.executable, str(LAUNCH), "--body", "kinematic", "--maze", str(maze), "--robot", robot_name(),
            "--store", str(out / "store.jsonl"), "--out", str(out / "fault")]
    proc = subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            stdin=subprocess.DEVNULL)
    said: list[tuple[float, str]] = []
    """launch's own lines on stderr, with when they came."""

    def read() -> None:
        assert proc.stderr is not None
        for line in proc.stderr:
            if line.startswith("launch: "):
                said.append((time.monotonic(), line.strip()))

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    victim = None
    try:
        deadline = time.monotonic() + timeout_s
        while victim is None or not (out / "fault" / "logs" / "controller.log").exists():
            if proc.poll() is not None or time.monotonic() > deadline:
                reader.join(5)
                return f"fault check: launch ended (exit {proc.poll()}) before the controller came alive: {last_words(said)}"
            victim = controller_of(psutil.Process(proc.pid))
            time.sleep(0.02)
        time.sleep(FAULT_AFTER_S)
        if proc.poll() is not None:
            reader.join(5)
            return f"fault check: the run ended (exit {proc.returncode}) before the controller was stopped: {last_words(said)}"
        victim.send_signal(signal.SIGSTOP)
        stopped = time.monotonic()
        proc.wait(timeout_s)
        reader.join(5)
        named = [(at, line) for at, line in said if "controller" in line]
        if not named:
            return (f"fault check: launch exited {proc.returncode} {time.monotonic() - stopped:.2f} s after SIGSTOP, "
                    f"never naming the controller: {last_words(said)}")
        at, line = named[0]
        return f"fault check: controller stopped; launch named it after {at - stopped:.2f} s ({line!r}, exit {proc.returncode})"
    except subprocess.TimeoutExpired:
        return f"fault check: launch still running {timeout_s:g} s after the controller was stopped (killed)"
    finally:
        if victim is not None and victim.is_running():
            victim.send_signal(signal.SIGCONT)
            victim.kill()
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def suite_check(*, out: Path, timeout_s: float) -> str:
    """mp-bench --jobs 4 over 12 generated 8x8 mazes (6 seeds, SWEN and NWES): solved and exit counts."""
    argv = [sys.executable, "-m", "bench.suite", "--no-shipped", "--sizes", "8x8", "--count", str(SUITE_RUNS // 2),
            "--priorities", "SWEN", "NWES", "--jobs", "4", "--timeout", f"{timeout_s:g}", "--out", str(out / "suite")]
    started = time.monotonic()
    with open(out / "suite.txt", "wb") as console:
        try:
            subprocess.run(argv, cwd=ROOT, stdout=console, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                           timeout=timeout_s * SUITE_RUNS / 4 + 60)
        except subprocess.TimeoutExpired:
            return f"mp-bench --jobs 4: did not end within {timeout_s * SUITE_RUNS / 4 + 60:.0f} s (killed)"
    wall_s = time.monotonic() - started
    try:
        rows = json.loads((out / "suite" / "results.json").read_text())
    except (OSError, ValueError):
        return f"mp-bench --jobs 4: no results.json (see {out / 'suite.txt'})"
    statuses = collections.Counter("timeout" if r["exit_status"] is None else r["exit_status"] for r in rows)
    false = sum(is_false_verdict(r) for r in rows)
    failures = collections.Counter(r["failure"] for r in rows if r["failure"])
    return (f"mp-bench --jobs 4: {sum(r['solved'] for r in rows)}/{len(rows)} solved in {wall_s:.1f} s, exit statuses "
            f"{dict(sorted(statuses.items(), key=str))}, {false} false verdicts"
            + "".join(f"; {n}x {reason!r}" for reason, n in failures.most_common()))


def print_table(quiet: list[dict[str, Any]], loaded: list[dict[str, Any]], *, hogs_count: int) -> None:
    """The runs side by side, then the counts."""
    label = f"{hogs_count} hogs" if hogs_count else "quiet again"
    print(f"{'run':<28} {'quiet':>7} {'exit':>4} {'wall s':>7} | {label:>11} {'exit':>4} {'tree':>5} {'wall s':>7} "
          f"{'ratio':>6}  failure")
    for q, lo in zip(quiet, loaded):
        same = "=" if lo["tree"] is not None and lo["tree"] == q["tree"] else "DIFF"
        ratio = lo["launch_wall_s"] / q["launch_wall_s"] if q["launch_wall_s"] else float("nan")
        failure = lo["failure"] or (f"(quiet: {q['failure']})" if q["failure"] else "")
        print(f"{q['name']:<28} {verdict(q):>7} {q['exit_status']!s:>4} {q['launch_wall_s']:7.1f} | {verdict(lo):>11} "
              f"{lo['exit_status']!s:>4} {same:>5} {lo['launch_wall_s']:7.1f} {ratio:6.2f}  {failure}")
    equal = sum(lo["tree"] is not None and lo["tree"] == q["tree"] for q, lo in zip(quiet, loaded))
    print(f"{label}: {sum(r['solved'] for r in loaded)}/{len(loaded)} solved, {equal}/{len(loaded)} trees equal to "
          f"the quiet run's, {sum(map(is_false_verdict, loaded))} false verdicts (hung/died); quiet: "
          f"{sum(r['solved'] for r in quiet)}/{len(quiet)} solved, {sum(map(is_false_verdict, quiet))} false verdicts")


def main(argv: list[str] | None = None) -> int:
    parser = prologue.parser("python -m bench.load", __doc__)
    parser.add_argument("--hogs", type=int, default=4, help="CPU-bound processes beside the second pass (default %(default)s)")
    parser.add_argument("--quick", action="store_true", help="Maze_1 SWEN on the kinematic body only")
    parser.add_argument("--fault", action="store_true", help="also stop the controller mid-run and time launch's verdict")
    parser.add_argument("--suite", action="store_true", help=f"also run mp-bench --jobs 4 over {SUITE_RUNS} generated mazes")
    parser.add_argument("--timeout", type=float, default=180.0, help="seconds before a run is stopped (default %(default)s)")
    parser.add_argument("--out", type=Path, default=None, help="run folders (default runs/load-<time>/)")
    args = parser.parse_args(argv)
    if args.hogs < 0 or args.timeout <= 0:
        parser.error("--hogs must be >= 0 and --timeout > 0")
    out = (args.out or ROOT / "runs" / time.strftime("load-%Y%m%d-%H%M%S")).resolve()
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))  # the hogs' finally runs on SIGTERM too
    plan = runs(quick=args.quick, folder=out / "mazes")
    passes: list[list[dict[str, Any]]] = []
    checks: list[str] = []
    for phase, count in (("quiet", 0), ("loaded" if args.hogs else "again", args.hogs)):
        print(f"{phase}: {len(plan)} runs beside {count} hogs (cpu count {os.cpu_count()})", file=sys.stderr, flush=True)
        with hogs(count):
            passes.append(run_pass(plan, out=out / phase, timeout_s=args.timeout))
            if args.fault:
                checks.append(f"{phase}: " + fault_check(out=out / phase, timeout_s=args.timeout))
            if args.suite:
                checks.append(f"{phase}: " + suite_check(out=out / phase, timeout_s=args.timeout))
    print_table(*passes, hogs_count=args.hogs)
    for line in checks:
        print(line)
    print(f"runs: {out}/")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except KeyboardInterrupt:  # the hogs and the run in progress are gone already
        print("bench.load: interrupted", file=sys.stderr)
        sys.exit(130)

"""Soak: many consecutive launch.py runs of a maze, watching memory and file descriptors.

``python -m bench.soak [--runs 30] [--maze mazes/maze_1.txt] [--body kinematic]`` runs launch
``--runs`` times in a row and samples every 20 ms the resident memory (RSS) and the open file
descriptors (sockets and Zenoh's per-link shared-memory segments apart) of launch and of each
actor process. It prints one line per run (status, wall time, peak RSS, fds and sockets per
process) and, per process, the trend: the median of the last five runs over the median of the
first five; exit status 1 if a run failed, a process was left behind, Zenoh segments were left in
/dev/shm, or the trend of RSS or of the other fds exceeds --limit (the number of sockets and
segments follows how many peer links Zenoh's gossip opened, and is shown, not judged).
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import psutil

from bridge import prologue

ROOT = Path(__file__).resolve().parents[1]
NAMES = ("launch", "logger", "body", "controller", "agent")


@dataclass(kw_only=True)
class RunFigures:
    """Peaks of one run, per process name."""

    status: int
    wall_s: float
    rss_mb: dict[str, float] = field(default_factory=dict)
    fds: dict[str, int] = field(default_factory=dict)
    """Open descriptors that are neither sockets nor Zenoh link segments (files, pipes, event fds)."""
    sockets: dict[str, int] = field(default_factory=dict)
    """Sockets and Zenoh link segments: how many peer links gossip opens varies from run to run."""
    left_behind: int = 0
    segments: set[str] = field(default_factory=set)
    """The Zenoh shared-memory segments (/dev/shm/*.zenoh) the run's processes mapped that did not
    exist before it (they also map those that killed processes of other programs left behind)."""
    error: str = ""


def _name(proc: psutil.Process) -> str | None:
    try:
        argv: list[str] = proc.cmdline()
    except (psutil.NoSuchProcess, psutil.ZombieProcess, psutil.AccessDenied):
        return None
    for k, arg in enumerate(argv[:-1]):
        if arg == "-m" and argv[k + 1].startswith("actors."):
            return argv[k + 1].split(".", 1)[1]
    return None


def _children(pid: int) -> list[int]:
    """The child processes of pid, from /proc (psutil's children() reads every process's stat)."""
    found: list[int] = []
    try:
        for task in os.listdir(f"/proc/{pid}/task"):
            with open(f"/proc/{pid}/task/{task}/children") as f:
                found += [int(child) for child in f.read().split()]
    except OSError:
        pass
    return found


_PAGE_MB = os.sysconf("SC_PAGE_SIZE") / 2**20


def _rss_mb(pid: int) -> float:
    """Resident memory of pid in MB (/proc/PID/statm: size, resident, ... in pages)."""
    with open(f"/proc/{pid}/statm") as f:
        return int(f.read().split()[1]) * _PAGE_MB


def _descriptors(pid: int, segments: set[str]) -> tuple[int, int, int]:
    """(sockets, Zenoh link segments, other descriptors) open in process pid (Linux /proc); adds
    the segments' paths to ``segments``.

    With shared memory on (not in our sessions), Zenoh maps one or two /dev/shm/*.zenoh segments
    per peer link; like the sockets, their number follows how many links gossip opened, so both
    are counted apart from the other descriptors."""
    sockets = links = other = 0
    folder = Path(f"/proc/{pid}/fd")
    for fd in folder.iterdir():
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


SEGMENTS_KEPT = 0
"""Zenoh segments the runs may leave in /dev/shm: none, the sessions have shared memory off
(bridge.session). With it on, each launch left one for the next Zenoh process to remove, and
now and then a small one of a link's handshake stayed (docs/benchmarks.md)."""


def segments_left(runs: list[RunFigures]) -> list[str]:
    """The Zenoh segments the runs' processes created that are still in /dev/shm (those that were
    there before a run are not its own); more than SEGMENTS_KEPT means they pile up."""
    return sorted(path for r in runs for path in r.segments if os.path.exists(path))


def one_run(*, maze: Path, body: str, out: Path, store: Path, period_s: float = 0.02) -> RunFigures:
    """Run launch once to its end, sampling its processes; the peaks. store is the run store the
    launches share (each appends its run and reads the store back)."""
    from bridge.session import free_loopback_endpoint

    start = time.monotonic()
    before = {str(path) for path in Path("/dev/shm").glob("*.zenoh")}
    err = (out.parent / f"{out.name}.stderr").open("w+")
    proc = subprocess.Popen([sys.executable, "launch.py", "--listen", free_loopback_endpoint(), "--body", body,
                             "--maze", str(maze), "--out", str(out), "--store", str(store)],
                            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=err)
    figures = RunFigures(status=0, wall_s=0.0)
    children: dict[int, psutil.Process] = {}
    names: dict[int, str | None] = {proc.pid: "launch"}
    while proc.poll() is None:
        for pid in [proc.pid, *_children(proc.pid)]:
            if pid not in children and pid != proc.pid:
                try:
                    children[pid] = psutil.Process(pid)
                except psutil.Error:
                    continue
            if names.get(pid) is None:  # a child's command line is its parent's until it execs
                names[pid] = _name(children[pid])
            name = names[pid]
            if name is None:
                continue
            try:
                rss = _rss_mb(pid)
                sockets, links, fds = _descriptors(pid, figures.segments)
            except (OSError, ValueError):
                continue  # gone meanwhile
            figures.rss_mb[name] = max(figures.rss_mb.get(name, 0.0), rss)
            figures.fds[name] = max(figures.fds.get(name, 0), fds)
            figures.sockets[name] = max(figures.sockets.get(name, 0), sockets + links)
        time.sleep(period_s)
    figures.status = proc.returncode
    err.seek(0)
    lines = [ln for ln in err.read().splitlines() if ln.startswith("launch:") or "Error" in ln]
    figures.error = lines[-1] if figures.status and lines else ""
    err.close()
    figures.wall_s = time.monotonic() - start
    figures.segments -= before
    figures.left_behind = sum(1 for c in children.values() if c.is_running() and c.status() != psutil.STATUS_ZOMBIE)
    return figures


def growth(runs: list[RunFigures], metric: str, name: str, *, window: int = 5) -> tuple[float, float]:
    """(trend, largest): the median of the last ``window`` runs and the largest run after the
    first ``window``, each relative to the median of the first ``window`` runs (0.1 = 10 %).

    Each launch starts fresh processes, and how many peer links Zenoh's gossip opens varies from
    run to run by a few descriptors: one run is noise, a leak shows as a drift of the medians."""
    values = [v for v in (getattr(r, metric).get(name) for r in runs) if v is not None]
    window = max(1, min(window, len(values) // 2))
    if len(values) < 2:
        return 0.0, 0.0
    early = statistics.median(values[:window])
    return statistics.median(values[-window:]) / early - 1.0, max(values[window:]) / early - 1.0


def main(argv: list[str] | None = None) -> int:
    parser = prologue.parser("python -m bench.soak", __doc__)
    parser.add_argument("--runs", type=int, default=30)
    parser.add_argument("--maze", type=Path, default=ROOT / "mazes" / "maze_1.txt")
    parser.add_argument("--body", default="kinematic")
    parser.add_argument("--limit", type=float, default=0.10, help="largest growth allowed (default %(default)s)")
    args = parser.parse_args(argv)
    runs: list[RunFigures] = []
    with tempfile.TemporaryDirectory(prefix="mp-soak-") as tmp:
        for k in range(args.runs):
            fig = one_run(maze=args.maze, body=args.body, out=Path(tmp) / f"run{k}", store=Path(tmp) / "store.jsonl")
            runs.append(fig)
            cells = "  ".join(f"{n} {fig.rss_mb.get(n, 0):5.1f} MB/{fig.fds.get(n, 0):2d} fd/{fig.sockets.get(n, 0):2d} so"
                              for n in NAMES)
            print(f"run {k + 1:2d}: status {fig.status} {fig.wall_s:5.1f} s  {cells}  left behind {fig.left_behind}"
                  + (f"  {fig.error}" if fig.error else ""), flush=True)
    print(f"\n{len(runs)} runs, wall time median {statistics.median(r.wall_s for r in runs):.1f} s")
    worst = 0.0
    for name in NAMES:
        (rss, rss_max), (fds, fds_max) = growth(runs, "rss_mb", name), growth(runs, "fds", name)
        sockets, sockets_max = growth(runs, "sockets", name)
        worst = max(worst, rss, fds)
        print(f"{name:10s} peak RSS run 1 {runs[0].rss_mb.get(name, 0):6.1f} MB, trend {rss:+6.1%} "
              f"(largest run {rss_max:+6.1%}); other fds run 1 {runs[0].fds.get(name, 0):3d}, trend {fds:+6.1%} "
              f"(largest run {fds_max:+6.1%}); sockets run 1 {runs[0].sockets.get(name, 0):2d}, trend {sockets:+6.1%} "
              f"(largest run {sockets_max:+6.1%})")
    failed = [k + 1 for k, r in enumerate(runs) if r.status != 0]
    behind = sum(r.left_behind for r in runs)
    left = segments_left(runs)
    ok = not failed and not behind and len(left) <= SEGMENTS_KEPT and worst <= args.limit
    print(f"{'PASS' if ok else 'FAIL'}: failed runs {failed or 'none'}, processes left behind {behind}, "
          f"Zenoh segments of theirs left in /dev/shm {len(left)} (at most {SEGMENTS_KEPT}), largest trend {worst:+.1%} (limit {args.limit:.0%})")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

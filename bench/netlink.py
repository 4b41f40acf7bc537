"""A degraded network link between two network namespaces: the body on "another host".

Two namespaces (the body's, the base's) are joined by a point-to-point link of two TUN devices,
one in each (``10.77.0.1`` on the body's side, ``10.77.0.2`` on the base's), and one relay
process that reads every IP packet from one TUN and writes it into the other after a delay drawn
per packet, uniformly from ``delay ± jitter`` (netem's default jitter; packets overtake each other
as under netem), dropping a share at random in each direction, and dropping everything while the
link is cut (``Link.cut``). For the processes it is a real link: their TCP (Zenoh) sessions cross
two kernel network stacks with real delay, reordering, loss and retransmission.

Why a TUN relay and not a veth pair with netem: netem is a kernel queueing discipline
(``sch_netem``), and a kernel built without it has no way to delay or drop packets from ``tc``
(``Specified qdisc kind is unknown``), while TUN (``CONFIG_TUN``) is in nearly every kernel. One
path is kept, the one that runs everywhere, so that what is measured is what is tested.

Needs root (network namespaces, ``/dev/net/tun``); ``unavailable()`` says why it cannot run.

    python -m bench.netlink [--maze FILE] [--cut-at-s 10]

runs the freenove body's hardware-free double in the body's namespace and the rest of the
robot (``launch.py --body remote``) in the base's, over plain loopback, over the 50 ms ± 20 ms /
2 % link, and over that link cut once for 0.5 s, and prints each run's robot and wall time, its
tree against the loopback run's, and how often the wheels were stopped for want of a command.
"""

from __future__ import annotations

import argparse
import fcntl
import heapq
import itertools
import json
import math
import os
import random
import re
import select
import shutil
import struct
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import IO, Any

BODY_IP = "10.77.0.1"
BASE_IP = "10.77.0.2"
TUNSETIFF = 0x400454CA
IFF_TUN = 0x0001
IFF_NO_PI = 0x1000
MAX_PACKET = 65535
RELAY_PRIORITY = 10
"""The relay's real-time (SCHED_FIFO) priority: it is idle but for a moment per packet."""


@dataclass(frozen=True, kw_only=True)
class LinkProfile:
    """What the link does to each packet, in each direction."""

    delay_s: float = 0.050
    jitter_s: float = 0.020
    """Each packet's delay is uniform in delay_s ± jitter_s."""
    loss: float = 0.02
    """The share of packets dropped at random."""
    seed: int = 0

    def __post_init__(self) -> None:
        if not (0.0 <= self.jitter_s <= self.delay_s):
            raise ValueError(f"jitter {self.jitter_s} s: allowed 0 to the delay ({self.delay_s} s)")
        if not (0.0 <= self.loss < 1.0):
            raise ValueError(f"loss {self.loss}: allowed 0 <= loss < 1")


WIFI = LinkProfile()
"""A poor Wi-Fi link: 50 ms ± 20 ms each way, 2 % of the packets lost."""


def unavailable() -> str | None:
    """Why a Link cannot be made on this machine (None: it can)."""
    if os.geteuid() != 0:
        return "network namespaces and TUN devices need root"
    if shutil.which("ip") is None:
        return "no `ip` command (iproute2)"
    if not os.path.exists("/dev/net/tun"):
        return "no /dev/net/tun (kernel without CONFIG_TUN, or not in this container)"
    probe = f"mp-probe-{os.getpid()}"
    made = subprocess.run(["ip", "netns", "add", probe], capture_output=True, text=True)
    if made.returncode != 0:
        return f"`ip netns add` fails: {made.stderr.strip()}"
    subprocess.run(["ip", "netns", "del", probe], capture_output=True)
    try:
        os.close(open_tun(f"mpp{os.getpid() % 100000}"))
    except OSError as exc:
        return f"cannot make a TUN device: {exc.strerror}"
    return None


def open_tun(name: str) -> int:
    """A new TUN device (IP packets, no extra header) in this process's namespace: its file descriptor."""
    fd = os.open("/dev/net/tun", os.O_RDWR)
    try:
        fcntl.ioctl(fd, TUNSETIFF, struct.pack("16sH", name.encode(), IFF_TUN | IFF_NO_PI))
    except OSError:
        os.close(fd)
        raise
    return fd


def _ip(*args: str) -> None:
    done = subprocess.run(["ip", *args], capture_output=True, text=True)
    if done.returncode != 0:
        raise OSError(f"ip {' '.join(args)}: {done.stderr.strip()}")


_LINKS = itertools.count()


class Link:
    """Two network namespaces joined by the relay's degraded link; ``close`` removes them."""

    def __init__(self, *, profile: LinkProfile = WIFI, tag: str | None = None) -> None:
        tag = tag or f"{os.getpid() % 100000}{next(_LINKS)}"
        self.profile = profile
        self.body_ns = f"mp-{tag}-body"
        self.base_ns = f"mp-{tag}-base"
        self.cuts: list[tuple[float, float]] = []
        """Each cut's start and end (time.monotonic, as the relay saw them)."""
        self._relay: subprocess.Popen[str] | None = None
        self._made: list[str] = []
        fds: list[int] = []
        try:
            for ns in (self.body_ns, self.base_ns):
                _ip("netns", "add", ns)
                self._made.append(ns)
            for ns, local, peer, end in ((self.body_ns, BODY_IP, BASE_IP, "b"), (self.base_ns, BASE_IP, BODY_IP, "s")):
                name = f"mp{tag}{end}"
                fds.append(open_tun(name))
                _ip("link", "set", name, "netns", ns)
                _ip("-n", ns, "addr", "add", local, "peer", peer, "dev", name)
                _ip("-n", ns, "link", "set", name, "up")
                _ip("-n", ns, "link", "set", "lo", "up")
            self._relay = subprocess.Popen(
                [sys.executable, "-m", "bench.netlink", "relay", "--fds", f"{fds[0]},{fds[1]}",
                 "--delay-s", str(profile.delay_s), "--jitter-s", str(profile.jitter_s), "--loss", str(profile.loss),
                 "--seed", str(profile.seed)],
                pass_fds=fds, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, cwd=Path(__file__).parents[1])
            self._reply()  # "ready"
        except BaseException:
            self.close()
            raise
        finally:
            for fd in fds:
                os.close(fd)

    def _reply(self) -> str:
        assert self._relay is not None and self._relay.stdout is not None
        line = self._relay.stdout.readline()
        if not line:
            raise OSError(f"the link's relay exited ({self._relay.wait()})")
        return line.strip()

    def _ask(self, command: str) -> str:
        assert self._relay is not None and self._relay.stdin is not None
        self._relay.stdin.write(command + "\n")
        self._relay.stdin.flush()
        return self._reply()

    def cut(self, duration_s: float) -> tuple[float, float]:
        """Drop every packet, both ways, for duration_s from now: its start and end (time.monotonic)."""
        _, start, end = self._ask(f"cut {duration_s}").split()
        self.cuts.append((float(start), float(end)))
        return self.cuts[-1]

    def stats(self) -> dict[str, Any]:
        """What the relay did since the last call: packets forwarded, lost at random, dropped by
        cuts; their delays."""
        result: dict[str, Any] = json.loads(self._ask("stats"))
        return result

    def argv(self, ns: str, argv: Sequence[str]) -> list[str]:
        """argv run inside the namespace ns."""
        return ["ip", "netns", "exec", ns, *argv]

    def close(self) -> None:
        """Stop the relay and remove both namespaces (the processes inside must be gone first)."""
        relay, self._relay = self._relay, None
        if relay is not None:
            if relay.stdin is not None:
                relay.stdin.close()
            try:
                relay.wait(timeout=5)
            except subprocess.TimeoutExpired:
                relay.kill()
                relay.wait()
            if relay.stdout is not None:
                relay.stdout.close()
        for ns in reversed(self._made):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)
        self._made = []

    def __enter__(self) -> Link:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# --- the robot over the link ------------------------------------------------------------------


ROOT = Path(__file__).resolve().parents[1]
STATUS_LINE = re.compile(r"^robot time\s+([0-9.]+) s")
"""launch's plain status line (actors.agent.console), every few seconds of a run."""
WHEELS_STOPPED = "wheels stopped"
"""The body actor's line when no wheel command came for its command timeout (actors.body.actor)."""
WHEELS_BRAKED = "wheels braked"
"""The car core's watchdog thread's line (actors.body.freenove.core)."""


@dataclass(frozen=True, kw_only=True)
class Car:
    """A car's TLS certificate and users file, and the laptop's files (docs/security.md)."""

    ca: Path
    certificate: Path
    private_key: Path
    users: Path
    car: Path
    """The car's credentials file."""
    laptop: Path

    def body_argv(self) -> list[str]:
        return ["--tls-cert", str(self.certificate), "--tls-key", str(self.private_key),
                "--credentials", str(self.car), "--users", str(self.users)]

    def base_argv(self) -> list[str]:
        return ["--tls-ca", str(self.ca), "--credentials", str(self.laptop), "--users", str(self.users)]


def make_car(folder: Path) -> Car:
    """A CA, a car certificate for BODY_IP and 127.0.0.1, and a users file for the car and the laptop."""
    from tests.reliability.helpers import make_pki  # the test PKI: the benchmark runs from a checkout

    pki = make_pki(folder, addresses=("127.0.0.1", BODY_IP))
    files = {"users": "car:car-secret\nlaptop:laptop-secret\n", "car": "car:car-secret\n",
             "laptop": "laptop:laptop-secret\n"}
    for name, text in files.items():
        (folder / f"{name}.txt").write_text(text)
        (folder / f"{name}.txt").chmod(0o600)
    return Car(ca=pki.ca, certificate=pki.certificate, private_key=pki.private_key, users=folder / "users.txt",
               car=folder / "car.txt", laptop=folder / "laptop.txt")


def ideal_tree(maze: Path) -> dict[str, dict[str, str]]:
    """The tree of the maze's run in ideal conditions: config.conf's robot on the kinematic body
    in lockstep, in process."""
    from actors.agent.config import for_maze, load_config
    from actors.body.kinematic_sim import KinematicSim
    from actors.body.lockstep import run_lockstep
    from actors.controller.core import Controller
    from world.geometry import build_world
    from world.maze_file import load_maze

    world = build_world(load_maze(maze))
    result = run_lockstep(KinematicSim(world=world), Controller(config=for_maze(load_config(ROOT / "config.conf").robot, world)))
    if result is None or not result.solved:
        raise ValueError(f"{maze}: the ideal run does not solve it")
    return result.tree_dict


@dataclass(kw_only=True)
class RemoteRun:
    """One run of the remote body: what launch said, run.json, the body's stops, the link's work."""

    status: int
    stdout: str
    stderr: str
    record: dict[str, Any] | None
    """run.json (None: launch wrote none)."""
    wall_s: float
    """From launch's start to its exit."""
    body_lines: list[tuple[float, str]]
    """What the body printed (time.monotonic when read, the line)."""
    cut: tuple[float, float] | None = None
    link: dict[str, Any] | None = None
    """The relay's RelayStats.summary at the end (None: over loopback)."""

    def stops(self, kind: str = WHEELS_STOPPED) -> list[float]:
        """When the body said it stopped (WHEELS_STOPPED) or braked (WHEELS_BRAKED) the wheels."""
        return [at for at, line in self.body_lines if kind in line]


def _read_lines(stream: IO[str], into: list[tuple[float, str]], on_line: Any = None) -> threading.Thread:
    def read() -> None:
        for line in stream:
            into.append((time.monotonic(), line.rstrip("\n")))
            if on_line is not None:
                on_line(line)

    thread = threading.Thread(target=read, daemon=True)
    thread.start()
    return thread


def _end(proc: subprocess.Popen[str]) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def run_remote(*, link: Link, car: Car, maze: Path, out: Path, over_link: bool = True,
               cut_s: float | None = None, cut_after_robot_s: float = 7.0, timeout_s: float = 240.0,
               launch_args: Sequence[str] = ()) -> RemoteRun:
    """The freenove body's double in the body's namespace and ``launch.py --body remote`` in the
    base's, joined over the link (over_link=False: both in the base's, over loopback); with cut_s,
    the link is cut for cut_s once launch's status shows cut_after_robot_s of robot time. Every
    process started here is gone when it returns."""
    address = BODY_IP if over_link else "127.0.0.1"
    body_ns = link.body_ns if over_link else link.base_ns
    body_argv = [sys.executable, "-m", "actors.body", "--kind", "freenove", "--hardware", "fake", "--maze", str(maze),
                 "--listen", f"tls/{address}:7447", *car.body_argv()]
    launch_argv = [sys.executable, "launch.py", "--body", "remote", "--maze", str(maze), "--out", str(out),
                   "--connect", f"tls/{address}:7447", "--listen", "tcp/127.0.0.1:7500", *car.base_argv(), *launch_args]
    body_lines: list[tuple[float, str]] = []
    stderr_lines: list[tuple[float, str]] = []
    stdout_lines: list[tuple[float, str]] = []
    cut: list[tuple[float, float]] = []

    def on_status(line: str) -> None:
        match = STATUS_LINE.match(line)
        if cut_s is not None and not cut and match is not None and float(match.group(1)) >= cut_after_robot_s:
            cut.append(link.cut(cut_s))

    procs: list[subprocess.Popen[str]] = []
    try:
        body = subprocess.Popen(link.argv(body_ns, body_argv), cwd=ROOT, stdin=subprocess.DEVNULL,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        procs.append(body)
        assert body.stdout is not None
        readers = [_read_lines(body.stdout, body_lines)]
        started = time.monotonic()
        launch = subprocess.Popen(link.argv(link.base_ns, launch_argv), cwd=ROOT, stdin=subprocess.DEVNULL,
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        procs.append(launch)
        assert launch.stdout is not None and launch.stderr is not None
        readers += [_read_lines(launch.stderr, stderr_lines, on_status), _read_lines(launch.stdout, stdout_lines)]
        try:
            launch.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            raise TimeoutError(f"launch.py did not end within {timeout_s:g} s") from None
        wall_s = time.monotonic() - started
        _end(body)
        for reader in readers:
            reader.join(timeout=5)
    finally:
        for proc in reversed(procs):
            _end(proc)
    run_json = out / "run.json"
    return RemoteRun(status=launch.returncode, stdout="\n".join(line for _, line in stdout_lines),
                     stderr="\n".join(line for _, line in stderr_lines),
                     record=json.loads(run_json.read_text()) if run_json.exists() else None, wall_s=wall_s,
                     body_lines=body_lines, cut=cut[0] if cut else None, link=link.stats() if over_link else None)


# --- the relay process ----------------------------------------------------------------------


@dataclass
class RelayStats:
    forwarded: int = 0
    lost: int = 0
    """Dropped at random (the profile's loss)."""
    cut: int = 0
    """Dropped because the link was cut when they entered or were due out."""
    delays_s: list[float] = field(default_factory=list)
    """Each forwarded packet's time from read to written."""

    def summary(self) -> dict[str, Any]:
        delays = sorted(self.delays_s)

        def at(q: float) -> float | None:
            return round(delays[min(len(delays) - 1, int(q * len(delays)))] * 1000.0, 2) if delays else None

        total = self.forwarded + self.lost
        return {"forwarded": self.forwarded, "lost": self.lost, "cut": self.cut,
                "loss": round(self.lost / total, 4) if total else None,
                "delay_ms": {"min": at(0.0), "median": at(0.5), "p99": at(0.99), "max": at(1.0)}}


def relay(fds: tuple[int, int], profile: LinkProfile, control: IO[str], replies: IO[str]) -> RelayStats:
    """Forward packets between the two TUNs through the profile until control ends.

    control takes one command a line: ``cut SECONDS`` (answered ``cut START END``) and
    ``stats`` (answered with RelayStats.summary as one line of JSON, then counted afresh)."""
    try:  # the link's timing must not depend on what else the machine runs
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(RELAY_PRIORITY))
    except OSError:
        pass
    rng = random.Random(profile.seed)
    stats = RelayStats()
    due: list[tuple[float, int, int, float, bytes]] = []  # (out at, order, out fd, read at, packet)
    order = 0
    cut_from = cut_until = 0.0
    peer = {fds[0]: fds[1], fds[1]: fds[0]}
    for fd in fds:
        os.set_blocking(fd, False)
    control_fd = control.fileno()
    poller = select.poll()
    for fd in (*fds, control_fd):
        poller.register(fd, select.POLLIN)
    replies.write("ready\n")
    replies.flush()
    while True:
        now = time.monotonic()
        wait_ms = max(0, math.ceil((due[0][0] - now) * 1000.0)) if due else 1000
        for fd, _ in poller.poll(wait_ms):
            if fd == control_fd:
                line = control.readline()
                if not line:
                    return stats
                words = line.split()
                if words and words[0] == "cut":
                    cut_from = time.monotonic()
                    cut_until = cut_from + float(words[1])
                    replies.write(f"cut {cut_from:.6f} {cut_until:.6f}\n")
                elif words and words[0] == "stats":
                    replies.write(json.dumps(stats.summary()) + "\n")
                    stats = RelayStats()
                replies.flush()
                continue
            while True:
                try:
                    packet = os.read(fd, MAX_PACKET)
                except BlockingIOError:
                    break
                read_at = time.monotonic()
                if read_at < cut_until:
                    stats.cut += 1
                elif rng.random() < profile.loss:
                    stats.lost += 1
                else:
                    out_at = read_at + rng.uniform(profile.delay_s - profile.jitter_s, profile.delay_s + profile.jitter_s)
                    heapq.heappush(due, (out_at, order, peer[fd], read_at, packet))
                    order += 1
        now = time.monotonic()
        while due and due[0][0] <= now:
            _, _, out, read_at, packet = heapq.heappop(due)
            if cut_from <= now < cut_until:
                stats.cut += 1
                continue
            try:
                os.write(out, packet)
            except OSError:
                stats.cut += 1  # the device is going away
                continue
            stats.forwarded += 1
            stats.delays_s.append(now - read_at)


def relay_main(argv: Sequence[str]) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.netlink relay")
    parser.add_argument("--fds", required=True)
    parser.add_argument("--delay-s", type=float, required=True)
    parser.add_argument("--jitter-s", type=float, required=True)
    parser.add_argument("--loss", type=float, required=True)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    a, b = (int(text) for text in args.fds.split(","))
    profile = LinkProfile(delay_s=args.delay_s, jitter_s=args.jitter_s, loss=args.loss, seed=args.seed)
    relay((a, b), profile, sys.stdin, sys.stdout)
    return 0


SCENARIOS = ("loopback", "link", "cut")


def bench_main(argv: Sequence[str]) -> int:
    from bridge import prologue
    from world.generator import generate_maze
    from world.maze_file import format_maze

    parser = prologue.parser("python -m bench.netlink", __doc__)
    parser.add_argument("--maze", type=Path, default=None, help="maze file (default: a generated 3x3, seed 9)")
    parser.add_argument("--runs", type=int, default=1, help="runs of each scenario, interleaved (default 1)")
    parser.add_argument("--cut-s", type=float, default=0.5, help="how long the link is cut (default 0.5 s)")
    parser.add_argument("--cut-at-s", type=float, default=7.0,
                        help="the cut comes once launch's status shows this much robot time (default 7 s)")
    args = parser.parse_args(argv)
    reason = unavailable()
    if reason is not None:
        print(f"bench.netlink: cannot make the link: {reason}", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory(prefix="mp-netlink-") as tmp:
        folder = Path(tmp)
        maze = args.maze
        if maze is None:
            maze = folder / "gen_3x3_s9.txt"
            maze.write_text(format_maze(generate_maze(width=3, height=3, seed=9)))
        car = make_car(folder / "car")
        ideal = ideal_tree(maze)
        print(f"{maze.name}: the freenove double in one namespace, launch.py --body remote in another; "
              f"link {WIFI.delay_s * 1e3:.0f} ms +- {WIFI.jitter_s * 1e3:.0f} ms each way, {WIFI.loss:.0%} lost, "
              f"cut {args.cut_s:g} s at {args.cut_at_s:g} s robot time")
        rows: dict[str, list[RemoteRun]] = {name: [] for name in SCENARIOS}
        for k in range(args.runs):
            for name in SCENARIOS:
                with Link() as link:
                    run = run_remote(link=link, car=car, maze=maze, out=folder / f"{name}{k}", over_link=name != "loopback",
                                     cut_s=args.cut_s if name == "cut" else None, cut_after_robot_s=args.cut_at_s)
                rows[name].append(run)
                print(f"  {describe(name, run, ideal)}", flush=True)
        print(summary(rows, ideal))
    return 0


def describe(name: str, run: RemoteRun, ideal: dict[str, dict[str, str]]) -> str:
    """One run's line: outcome, its tree against the ideal one, robot and wall time, the wheels
    stopped, the link's work."""
    record = run.record or {}
    same = "ideal tree" if record.get("tree_dict") == ideal else "OTHER TREE"
    verdict = "SOLVED" if record.get("solved") else f"FAILED ({record.get('failure')})"
    link = "" if run.link is None else (f", link: {run.link['forwarded']} packets, {run.link['loss']:.1%} lost, "
                                        f"{run.link['cut']} cut, delay median {run.link['delay_ms']['median']} ms")
    return (f"{name:8s} exit {run.status} {verdict}, {same}, {record.get('collisions')} collisions: "
            f"robot {record.get('sim_time_s') or 0:.1f} s, "
            f"wall {record.get('wall_time_s') or 0:.1f} s (launch {run.wall_s:.1f} s); wheels stopped "
            f"{len(run.stops())}, braked {len(run.stops(WHEELS_BRAKED))}{link}")


def summary(rows: dict[str, list[RemoteRun]], ideal: dict[str, dict[str, str]]) -> str:
    """Medians per scenario, and each against loopback's; how many solved, with the ideal tree."""
    def median(runs: list[RemoteRun], key: str) -> float:
        values = sorted(float((r.record or {}).get(key) or 0.0) for r in runs)
        return values[len(values) // 2] if values else 0.0

    base = median(rows["loopback"], "sim_time_s") or 1.0
    lines = ["median       robot s  x loopback  wall s  solved  ideal tree  wheels stopped (median)"]
    for name, runs in rows.items():
        solved = sum(1 for r in runs if (r.record or {}).get("solved"))
        exact = sum(1 for r in runs if (r.record or {}).get("tree_dict") == ideal)
        stops = sorted(len(r.stops()) for r in runs)
        lines.append(f"{name:10s} {median(runs, 'sim_time_s'):9.1f} {median(runs, 'sim_time_s') / base:10.2f} "
                     f"{median(runs, 'wall_time_s'):7.1f} {solved:4d}/{len(runs)} {exact:6d}/{len(runs)}"
                     f"     {stops[len(stops) // 2] if stops else 0}")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["relay"]:
        return relay_main(argv[1:])
    return bench_main(argv)


if __name__ == "__main__":
    sys.exit(main())

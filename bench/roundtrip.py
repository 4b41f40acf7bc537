"""Frame -> wheel-command round trip between two actor processes over Zenoh (loopback).

Prints median and p99 in microseconds for the actor runtime (typed messages, the lockstep hot
path exactly as the body and controller use it: handlers on Zenoh's thread) and, as the baseline measured in the same run, for bare Zenoh
callbacks with raw bytes in two plain processes; and the ratio of the two. Then the actor round
trip again with what a default launch adds (bridge.access: user/password authentication on every
link and the access control on every session, the body and controller in their roles), and its
ratio to the open one, measured in the same run (target: at most 2 % more).

    python -m bench.roundtrip [--count 3000]
"""

from __future__ import annotations

import argparse
import asyncio
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from bridge import prologue
from bridge.access import LaunchSecrets, make_secrets
from bridge.actor import Actor, run_actor
from bridge.keys import Keys, Topics
from bridge.messages import Frame, WheelCommand
from bridge.security import Security
from bridge.session import Endpoints, free_loopback_endpoint, open_session

ROOT = Path(__file__).resolve().parents[1]
ROUNDS = 2
"""Open and secured actor round trips alternate this many times (count / ROUNDS samples each)."""


class Echo(Actor):
    """Answers every frame with a command of the same seq, like a controller with no thinking."""

    name = "controller"
    needs_logger = False

    async def main(self) -> int:
        pub = self.topic_publisher(Topics.WHEELS)
        self.subscribe_topic(Topics.FRAME, lambda f: pub.put(WheelCommand(seq=f.seq, left_rad_s=1.0, right_rad_s=1.0)),
                             in_thread=True)
        await self.stop_requested.wait()
        return 0


class Probe(Actor):
    """Publishes frames one at a time and times each answer, like the lockstep body's thread."""

    name = "body"
    needs_logger = False

    def __init__(self, *, count: int, **kw):  # type: ignore[no-untyped-def]
        super().__init__(**kw)
        self.count = count
        self.samples_us: list[float] = []

    async def main(self) -> int:
        pub = self.topic_publisher(Topics.FRAME)
        got = threading.Event()
        want = {"seq": -1}

        def on_cmd(cmd: WheelCommand) -> None:
            if cmd.seq == want["seq"]:
                got.set()

        self.subscribe_topic(Topics.WHEELS, on_cmd, in_thread=True)

        def loop() -> None:
            seq = 0
            warmup = 200
            while len(self.samples_us) < self.count:
                want["seq"] = seq
                got.clear()
                t0 = time.perf_counter()
                pub.put(Frame(seq=seq, t_s=seq * 0.05, front_m=0.3, left_m=0.16, right_m=None, yaw_deg=90.0))
                if got.wait(0.5) and seq >= warmup:
                    self.samples_us.append((time.perf_counter() - t0) * 1e6)
                seq += 1

        await asyncio.to_thread(loop)
        return 0


def raw_echo(endpoint: str, key: str) -> None:
    """Baseline echo: bare Zenoh callback, raw bytes, no asyncio."""
    session = open_session(Endpoints(connect=(endpoint,)))
    pub = session.declare_publisher(key + "/b")
    session.declare_subscriber(key + "/a", lambda s: pub.put(s.payload.to_bytes()))
    threading.Event().wait()


def raw_probe(endpoint: str, key: str, count: int) -> list[float]:
    session = open_session(Endpoints(connect=(endpoint,)))
    got = threading.Event()
    session.declare_subscriber(key + "/b", lambda s: got.set())
    pub = session.declare_publisher(key + "/a")
    out: list[float] = []
    i = 0
    while len(out) < count:
        got.clear()
        t0 = time.perf_counter()
        pub.put(b'{"seq":%d}' % i)
        if got.wait(0.5) and i >= 200:
            out.append((time.perf_counter() - t0) * 1e6)
        i += 1
    session.close()
    return out


def secured(folder: str | None, role: str) -> Security | None:
    """The role's files of a launch folder (None: open, as --insecure)."""
    if folder is None:
        return None
    secrets = LaunchSecrets(folder=Path(folder))
    return Security(credentials=secrets.credentials(role), users=secrets.users, access=secrets.access,
                    zid=secrets.zid(role))


def actor_roundtrip(hub_endpoint: str, count: int, *, secrets: str | None) -> list[float]:
    """The Echo actor in a process and the Probe here, both joining the hub (with their roles'
    files of a launch folder, or open)."""
    argv = [sys.executable, "-m", "bench.roundtrip", "--role", "echo", "--hub", hub_endpoint]
    echo = subprocess.Popen(argv + (["--secrets", secrets] if secrets else []), cwd=ROOT)
    try:
        time.sleep(1.0)
        probe = Probe(count=count, keys=Keys(robot="bench"),
                      endpoints=Endpoints(connect=(hub_endpoint,), security=secured(secrets, "body")))
        run_actor(probe)
    finally:
        echo.terminate()
        echo.wait()
    return probe.samples_us


def stats(samples: list[float]) -> tuple[float, float]:
    ordered = sorted(samples)
    return statistics.median(ordered), ordered[int(0.99 * (len(ordered) - 1))]


def main(argv: list[str] | None = None) -> int:
    parser = prologue.parser("python -m bench.roundtrip", __doc__)
    parser.add_argument("--count", type=int, default=3000)
    parser.add_argument("--role", choices=("echo", "raw-echo"), default=None, help=argparse.SUPPRESS)
    parser.add_argument("--hub", default=None, help=argparse.SUPPRESS)
    parser.add_argument("--robot", default="bench", help=argparse.SUPPRESS)
    parser.add_argument("--secrets", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.role == "echo":
        return run_actor(Echo(keys=Keys(robot=args.robot),
                              endpoints=Endpoints(connect=(args.hub,), security=secured(args.secrets, "controller"))))
    if args.role == "raw-echo":
        raw_echo(args.hub, f"bench/{args.robot}")
        return 0

    hub_endpoint = free_loopback_endpoint()
    hub = open_session(Endpoints(mode="router", listen=(hub_endpoint,)))
    try:
        echo = subprocess.Popen([sys.executable, "-m", "bench.roundtrip", "--role", "raw-echo", "--hub", hub_endpoint], cwd=ROOT)
        time.sleep(1.0)
        raw = raw_probe(hub_endpoint, "bench/bench", args.count)
        echo.terminate()
        echo.wait()
    finally:
        hub.close()
    open_us: list[float] = []
    secure_us: list[float] = []
    with tempfile.TemporaryDirectory(prefix="roundtrip_") as tmp:
        secrets = make_secrets(parent=Path(tmp), keys=Keys(robot="bench"))
        for _ in range(ROUNDS):  # interleaved, so that a machine that changes speed moves both
            open_hub, secure_hub = free_loopback_endpoint(), free_loopback_endpoint()
            for endpoint, folder, samples in ((open_hub, None, open_us), (secure_hub, str(secrets.folder), secure_us)):
                hub = open_session(Endpoints(mode="router", listen=(endpoint,), security=secured(folder, "launch")))
                try:
                    samples += actor_roundtrip(endpoint, args.count // ROUNDS, secrets=folder)
                finally:
                    hub.close()
    raw_med, raw_p99 = stats(raw)
    act_med, act_p99 = stats(open_us)
    print(f"baseline  bare zenoh callbacks, raw bytes : median {raw_med:7.1f} us   p99 {raw_p99:7.1f} us   (n={len(raw)})")
    print(f"actors    frame -> wheel command, typed   : median {act_med:7.1f} us   p99 {act_p99:7.1f} us   (n={len(open_us)})")
    print(f"ratio     actors / baseline               : median {act_med / raw_med:5.2f}x   p99 {act_p99 / raw_p99:5.2f}x")
    print(f"target    median under 300 us             : {'met' if act_med < 300 else 'NOT met'}")
    sec_med, sec_p99 = stats(secure_us)
    print(f"secured   authentication + access control : median {sec_med:7.1f} us   p99 {sec_p99:7.1f} us   (n={len(secure_us)})")
    print(f"ratio     secured / open actors           : median {sec_med / act_med:5.3f}x   p99 {sec_p99 / act_p99:5.3f}x"
          f"   (target median <= 1.02: {'met' if sec_med / act_med <= 1.02 else 'NOT met'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Frame -> wheel-command round trip between two actor processes over Zenoh (loopback).

Prints median and p99 in microseconds for the actor runtime (typed messages, the lockstep hot
path exactly as the body and controller use it: handlers on Zenoh's thread) and, as the baseline measured in the same run, for bare Zenoh
callbacks with raw bytes in two plain processes; and the ratio of the two. Then what a default
launch adds (bridge.access: user/password authentication on every link and the access control on
every session, the body and controller in their roles): an open and a secured chain (hub + echo
actor each) run side by side, and one probe alternates between them sample by sample (ABBA), so
that a machine changing speed moves both alike (target: at most 2 % more).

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
from bridge.publisher import Publisher
from bridge.security import Security
from bridge.session import Endpoints, free_loopback_endpoint, open_session
from bridge.subscriber import Subscription

ROOT = Path(__file__).resolve().parents[1]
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


def start_echo(hub_endpoint: str, *, secrets: str | None) -> subprocess.Popen[bytes]:
    """The Echo actor in a process of its own, joining the hub (with the controller's files, or open)."""
    argv = [sys.executable, "-m", "bench.roundtrip", "--role", "echo", "--hub", hub_endpoint]
    return subprocess.Popen(argv + (["--secrets", secrets] if secrets else []), cwd=ROOT)


def actor_roundtrip(hub_endpoint: str, count: int) -> list[float]:
    """The Echo actor in a process and the Probe actor here, both joining the (open) hub."""
    echo = start_echo(hub_endpoint, secrets=None)
    try:
        time.sleep(1.0)
        probe = Probe(count=count, keys=Keys(robot="bench"),
                      endpoints=Endpoints(connect=(hub_endpoint,)))
        run_actor(probe)
    finally:
        echo.terminate()
        echo.wait()
    return probe.samples_us


class Side:
    """One chain's end in the probe: a session as the body, its frame publisher and wheel subscription."""

    def __init__(self, *, hub_endpoint: str, secrets: str | None) -> None:
        keys = Keys(robot="bench")
        self.session = open_session(Endpoints(connect=(hub_endpoint,), security=secured(secrets, "body")))
        self.got = threading.Event()
        self.want = -1
        frame_key = keys.topic(Topics.FRAME)
        self.pub = Publisher(pub=self.session.declare_publisher(frame_key), key=frame_key, carries=Topics.FRAME.carries)
        self.sub = Subscription(session=self.session, key=keys.topic(Topics.WHEELS), kinds=Topics.WHEELS.carries,
                                handler=self._on_cmd)
        self.samples_us: list[float] = []

    def _on_cmd(self, cmd: WheelCommand) -> None:
        if cmd.seq == self.want:
            self.got.set()

    def once(self, seq: int, *, keep: bool) -> None:
        self.want = seq
        self.got.clear()
        t0 = time.perf_counter()
        self.pub.put(Frame(seq=seq, t_s=seq * 0.05, front_m=0.3, left_m=0.16, right_m=None, yaw_deg=90.0))
        if self.got.wait(0.5) and keep:
            self.samples_us.append((time.perf_counter() - t0) * 1e6)


def interleaved(count: int, secrets: str) -> tuple[list[float], list[float]]:
    """Open and secured round trips, alternating sample by sample (ABBA): (open, secured) samples."""
    endpoints = (free_loopback_endpoint(), free_loopback_endpoint())
    hubs = [open_session(Endpoints(mode="router", listen=(endpoint,), security=secured(folder, "launch")))
            for endpoint, folder in zip(endpoints, (None, secrets))]
    echoes = [start_echo(endpoint, secrets=folder) for endpoint, folder in zip(endpoints, (None, secrets))]
    try:
        time.sleep(1.5)
        sides = [Side(hub_endpoint=endpoint, secrets=folder) for endpoint, folder in zip(endpoints, (None, secrets))]
        warmup = 200
        seq = 0
        while min(len(side.samples_us) for side in sides) < count:
            order = sides if (seq // 2) % 2 == 0 else sides[::-1]
            for side in order:
                side.once(seq, keep=seq >= warmup)
                seq += 1
        for side in sides:
            side.session.close()
        return sides[0].samples_us, sides[1].samples_us
    finally:
        for echo in echoes:
            echo.terminate()
            echo.wait()
        for hub in hubs:
            hub.close()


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
    hub_endpoint = free_loopback_endpoint()
    hub = open_session(Endpoints(mode="router", listen=(hub_endpoint,)))
    try:
        open_us = actor_roundtrip(hub_endpoint, args.count)
    finally:
        hub.close()
    with tempfile.TemporaryDirectory(prefix="roundtrip_") as tmp:
        secrets = make_secrets(parent=Path(tmp), keys=Keys(robot="bench"))
        pair_open_us, secure_us = interleaved(args.count, str(secrets.folder))
    raw_med, raw_p99 = stats(raw)
    act_med, act_p99 = stats(open_us)
    print(f"baseline  bare zenoh callbacks, raw bytes : median {raw_med:7.1f} us   p99 {raw_p99:7.1f} us   (n={len(raw)})")
    print(f"actors    frame -> wheel command, typed   : median {act_med:7.1f} us   p99 {act_p99:7.1f} us   (n={len(open_us)})")
    print(f"ratio     actors / baseline               : median {act_med / raw_med:5.2f}x   p99 {act_p99 / raw_p99:5.2f}x")
    print(f"target    median under 300 us             : {'met' if act_med < 300 else 'NOT met'}")
    pair_med, pair_p99 = stats(pair_open_us)
    sec_med, sec_p99 = stats(secure_us)
    print("interleaved, sample by sample:")
    print(f"open      hub + echo actor                : median {pair_med:7.1f} us   p99 {pair_p99:7.1f} us   (n={len(pair_open_us)})")
    print(f"secured   authentication + access control : median {sec_med:7.1f} us   p99 {sec_p99:7.1f} us   (n={len(secure_us)})")
    print(f"ratio     secured / open                  : median {sec_med / pair_med:5.3f}x   p99 {sec_p99 / pair_p99:5.3f}x"
          f"   (target median <= 1.02: {'met' if sec_med / pair_med <= 1.02 else 'NOT met'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())

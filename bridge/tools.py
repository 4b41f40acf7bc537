"""Inspection tools: ``mp-echo``, ``mp-hz`` and ``mp-actors``.

They join the Zenoh network like any peer (default: connect to the hub of the newest running
launch, bridge.launches, else tcp/127.0.0.1:7447) and decode every MetalPhoenix message by its encoding's schema name.
A user error (a missing or malformed security file, a bad endpoint or robot name) is one line
on stderr naming the file or option at fault, and exit status 2.
"""

from __future__ import annotations

import argparse
import signal
import threading
import time
from collections import defaultdict
from collections.abc import Callable

import msgspec
import zenoh

from bridge import messages as m
from bridge.cli import add_zenoh_args, endpoints_from_args, key_tool_parser, keys_from_args
from bridge.keys import Keys, actor_of
from bridge.prologue import fail, one_line
from bridge.session import DEFAULT_HUB, open_session


def _keys(prog: str, args: argparse.Namespace) -> Keys:
    try:
        return keys_from_args(args)
    except ValueError as exc:
        fail(prog, exc)


def _session(prog: str, args: argparse.Namespace) -> zenoh.Session:
    """The tool's session; a bad option or security file is a one-line error and exit status 2
    (endpoints_from_args checks the files, bridge.security.check_tls_files)."""
    endpoints = endpoints_from_args(args)
    try:
        return open_session(endpoints)
    except ConnectionError as exc:
        fail(prog, one_line(exc))


def _subscribe(prog: str, session: zenoh.Session, keyexpr: str,
               callback: Callable[[zenoh.Sample], None]) -> zenoh.Subscriber[None]:
    try:
        return session.declare_subscriber(keyexpr, callback)
    except zenoh.ZError as exc:
        session.close()
        fail(prog, f"key expression {keyexpr!r}: {one_line(exc)}")


def decode_sample(sample: zenoh.Sample) -> str:
    """A sample as one line of JSON (decoded and validated when it is one of ours)."""
    payload = sample.payload.to_bytes()
    try:
        msg = m.decode_any(payload, str(sample.encoding))
        return m.encode(msg).decode()
    except m.SchemaError as exc:
        return f"<undecodable: {exc}> {payload[:200]!r}"


def echo_main(argv: list[str] | None = None) -> int:
    """mp-echo KEYEXPR: print every sample, one line each, with time and key."""
    parser = key_tool_parser("mp-echo", "Print every sample on a key expression, decoded.")
    parser.add_argument("--count", type=int, default=None, help="exit after this many samples")
    args = parser.parse_args(argv)
    session = _session(parser.prog, args)
    seen = 0
    done = threading.Event()
    lock = threading.Lock()

    def on_sample(sample: zenoh.Sample) -> None:
        nonlocal seen
        line = f"{time.strftime('%H:%M:%S')}.{int(time.time() * 1000) % 1000:03d} {sample.key_expr} {decode_sample(sample)}"
        with lock:
            if args.count is not None and seen >= args.count:
                return
            print(line, flush=True)
            seen += 1
            if args.count is not None and seen >= args.count:
                done.set()

    sub = _subscribe(parser.prog, session, args.keyexpr, on_sample)
    signal.signal(signal.SIGINT, lambda *_: done.set())
    done.wait(args.duration)
    sub.undeclare()
    session.close()
    return 0


def hz_main(argv: list[str] | None = None) -> int:
    """mp-hz KEYEXPR: message rate per key, printed every second."""
    parser = key_tool_parser("mp-hz", "Print the rate of every key matching a key expression.")
    args = parser.parse_args(argv)
    session = _session(parser.prog, args)
    counts: dict[str, int] = defaultdict(int)
    lock = threading.Lock()

    def on_sample(sample: zenoh.Sample) -> None:
        with lock:
            counts[str(sample.key_expr)] += 1

    sub = _subscribe(parser.prog, session, args.keyexpr, on_sample)
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    start = time.monotonic()
    last = start
    while not stop.wait(1.0):
        now = time.monotonic()
        with lock:
            snapshot = dict(counts)
            counts.clear()
        for key in sorted(snapshot):
            print(f"{key}: {snapshot[key] / (now - last):.1f} Hz", flush=True)
        last = now
        if args.duration is not None and now - start >= args.duration:
            break
    sub.undeclare()
    session.close()
    return 0


def actors_main(argv: list[str] | None = None) -> int:
    """mp-actors: the live actors of a robot, from their liveliness tokens and info queries."""
    parser = argparse.ArgumentParser(prog="mp-actors", description="List the live actors of a robot.")
    parser.add_argument("--wait", type=float, default=1.0, help="seconds to wait for tokens (default %(default)s)")
    add_zenoh_args(parser, default_connect=(DEFAULT_HUB,), attach=True)
    args = parser.parse_args(argv)
    keys = _keys(parser.prog, args)
    session = _session(parser.prog, args)
    time.sleep(args.wait)
    names = sorted({actor_of(str(r.ok.key_expr)) for r in session.liveliness().get(keys.alive_all, timeout=args.wait) if r.ok})
    if not names:
        print(f"no live actors under {keys.root}")
    for name in names:
        info = {}
        for reply in session.get(keys.info(name), timeout=args.wait):
            if reply.ok is not None:
                info = msgspec.json.decode(reply.ok.payload.to_bytes())
        extra = " ".join(f"{k}={v}" for k, v in info.items() if k != "actor")
        print(f"{keys.root}/alive/{name} {extra}".rstrip())
    session.close()
    return 0

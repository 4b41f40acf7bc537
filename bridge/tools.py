"""Inspection tools: ``mp-topics``, ``mp-echo``, ``mp-hz`` and ``mp-actors`` (read only).

They join the Zenoh network like any peer (default: connect to the hub of the newest running
launch, bridge.launches, else tcp/127.0.0.1:7447) and decode every MetalPhoenix message by its
encoding's schema name. A key expression that does not start with the namespace is relative to
the robot (``body/frame`` is ``mp/robot1/body/frame``; a topic's name, ``frame``, is its key), so
``--robot`` picks whose keys are read. Bad input (a security file, an endpoint, a robot name, a
field) is one line on stderr naming it and exit status 2; no hub answering within HUB_WAIT_S is
one line and exit status 1. Output is safe in a pipe: ``mp-echo | head -1`` ends quietly.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import queue
import signal
import sys
import threading
import time
import typing
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any, NoReturn

import msgspec
import zenoh

from bridge import messages as m
from bridge.cli import add_zenoh_args, endpoints_from_args, key_tool_parser, keys_from_args
from bridge.keys import TOPICS, Keys, actor_of, type_for_key
from bridge.prologue import fail, one_line
from bridge.session import DEFAULT_HUB, open_session

HUB_WAIT_S = 2.0
"""How long a tool waits for its first Zenoh link before it says that no hub answers."""
HZ_WINDOW = 10_000
"""The arrivals per key mp-hz computes its statistics over (ros2 topic hz's default window)."""


def _keys(prog: str, args: argparse.Namespace) -> Keys:
    try:
        return keys_from_args(args)
    except ValueError as exc:
        fail(prog, exc)


def _no_hub(prog: str, session: zenoh.Session, where: tuple[str, ...]) -> NoReturn:
    session.close()
    print(f"{prog}: no Zenoh hub answers at {', '.join(where) or 'any endpoint'} within {HUB_WAIT_S:g} s "
          "(is launch.py running? --connect names another hub)", file=sys.stderr, flush=True)
    raise SystemExit(1)


def join(prog: str, args: argparse.Namespace) -> zenoh.Session:
    """The tool's session, once linked to a peer or router. A bad option or security file is one
    line and exit status 2 (endpoints_from_args); no link within HUB_WAIT_S is one line and exit
    status 1 (nothing answers there, or it refused this tool's credentials)."""
    endpoints = endpoints_from_args(args)
    try:
        session = open_session(endpoints)
    except ConnectionError as exc:
        fail(prog, one_line(exc))
    deadline = time.monotonic() + HUB_WAIT_S
    while not (session.info.routers_zid() or session.info.peers_zid()):
        if time.monotonic() > deadline:
            _no_hub(prog, session, endpoints.connect)
        time.sleep(0.02)
    return session


def resolve_key(keyexpr: str | None, keys: Keys) -> str:
    """The absolute key expression a tool reads: None is every key of the robot, a topic's name
    its key, and an expression whose first chunk is not the namespace (nor a wildcard) is taken
    under the robot's root."""
    if keyexpr is None:
        return keys.all
    if keyexpr in TOPICS:
        return keys.topic(keyexpr)
    first = keyexpr.split("/", 1)[0]
    if first in (keys.namespace, "*", "**", "$*"):
        return keyexpr
    return f"{keys.root}/{keyexpr}"


def check_key(prog: str, keyexpr: str) -> str:
    """keyexpr, if Zenoh takes it as a key expression; else one line and exit status 2 (before
    the tool joins: bad input is said first)."""
    try:
        zenoh.KeyExpr(keyexpr)
    except (zenoh.ZError, ValueError) as exc:
        fail(prog, f"key expression {keyexpr!r}: {one_line(exc)}")
    return keyexpr


def _subscribe(prog: str, session: zenoh.Session, keyexpr: str,
               callback: Callable[[zenoh.Sample], None]) -> zenoh.Subscriber[None]:
    try:
        return session.declare_subscriber(keyexpr, callback)
    except zenoh.ZError as exc:
        session.close()
        fail(prog, f"key expression {keyexpr!r}: {one_line(exc)}")


def _decoded(sample: zenoh.Sample) -> m.Message | str:
    """The sample's message, or why it is none of ours (one line)."""
    payload = sample.payload.to_bytes()
    try:
        return m.decode_any(payload, str(sample.encoding))
    except m.SchemaError as exc:
        return f"<undecodable: {exc}> {payload[:200]!r}"


def robot_time_s(msg: m.Message) -> float | None:
    """The robot time a message carries (a truth batch: its newest), None if it carries none."""
    if isinstance(msg, m.TruthBatch):
        return msg.truths[-1].t_s if msg.truths else None
    if isinstance(msg, m.LogRecord):
        return msg.robot_time_s
    value = getattr(msg, "t_s", None)
    return float(value) if isinstance(value, (int, float)) else None


def _wall_clock(now_s: float) -> str:
    return f"{time.strftime('%H:%M:%S', time.localtime(now_s))}.{int(now_s * 1000) % 1000:03d}"


# --- field paths -------------------------------------------------------------------------


def field_of(value: object, path: list[str]) -> object:
    """The part of a decoded message (to_builtins) at path; KeyError if it has none."""
    for part in path:
        if isinstance(value, dict) and part in value:
            value = value[part]
        elif isinstance(value, list) and part.lstrip("-").isdigit() and -len(value) <= int(part) < len(value):
            value = value[int(part)]
        else:
            raise KeyError(part)
    return value


def check_field(kinds: tuple[type[m.Message], ...], path: list[str]) -> str | None:
    """Why no message of kinds has the field path (None: one has, or it cannot be told)."""
    def fits(kind: object, rest: list[str]) -> bool:
        if not rest:
            return True
        if isinstance(kind, type) and issubclass(kind, msgspec.Struct):
            hints = typing.get_type_hints(kind)
            return rest[0] in kind.__struct_fields__ and fits(hints[rest[0]], rest[1:])
        return True  # a list, dict, tuple or union: checked on each sample

    if any(fits(kind, path) for kind in kinds):
        return None
    fields = sorted({name for kind in kinds for name in kind.__struct_fields__})
    return (f"--field {'.'.join(path)}: no such field in {', '.join(k.__name__ for k in kinds)} "
            f"(fields: {', '.join(fields)})")


def _kinds_on(keyexpr: str) -> tuple[type[m.Message], ...]:
    """The message types a key expression without wildcards carries (empty: unknown)."""
    if "*" in keyexpr:
        return ()
    schema = type_for_key(keyexpr)
    if schema is None:
        return ()
    members = typing.get_args(schema) or (schema,)
    return tuple(kind for kind in members if isinstance(kind, type) and issubclass(kind, m.Message))


# --- the multi-line layout ---------------------------------------------------------------


def _scalar(value: object) -> str:
    return json.dumps(value, ensure_ascii=False)


def pretty_lines(value: object, indent: int = 0) -> Iterator[str]:
    """A decoded message (to_builtins) laid out one field a line, nested fields indented, a list
    of scalars on one line (ros2 topic echo's layout)."""
    pad = "  " * indent
    if isinstance(value, dict):
        for key, item in value.items():
            if isinstance(item, (dict, list)) and item and not _flat(item):
                yield f"{pad}{key}:"
                yield from pretty_lines(item, indent + 1)
            else:
                yield f"{pad}{key}: {_scalar(item)}"
    elif isinstance(value, list):
        for item in value:
            if isinstance(item, (dict, list)) and item and not _flat(item):
                lines = list(pretty_lines(item, indent + 1))
                yield f"{pad}- {lines[0].lstrip()}"
                yield from lines[1:]
            else:
                yield f"{pad}- {_scalar(item)}"
    else:
        yield f"{pad}{_scalar(value)}"


def _flat(value: dict[Any, Any] | list[Any]) -> bool:
    """A list of scalars (shown on one line)."""
    return isinstance(value, list) and all(not isinstance(item, (dict, list)) for item in value)


# --- output in a pipe --------------------------------------------------------------------


class _Out:
    """stdout that ends the tool quietly when the reader goes away (``| head -1``)."""

    def __init__(self) -> None:
        self.closed = False

    def write(self, text: str) -> bool:
        """Print text (a newline added); False once the reader has gone."""
        if self.closed:
            return False
        try:
            print(text, flush=True)
        except (BrokenPipeError, ValueError):
            self.closed = True
            # Python flushes stdout again at exit: point it at /dev/null so that says nothing.
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        return not self.closed


def _stop_on_sigint(event: threading.Event) -> None:
    signal.signal(signal.SIGINT, lambda *_: event.set())


# --- mp-echo -----------------------------------------------------------------------------


def echo_main(argv: list[str] | None = None) -> int:
    """mp-echo [KEYEXPR]: print every sample with wall time, robot time and key."""
    parser = key_tool_parser("mp-echo", "Print every sample on a key expression, decoded: wall clock, robot time "
                             "(t=seconds, '-' for a message without one), key, message.", default_key=None)
    parser.add_argument("--count", type=int, default=None, help="exit after this many samples")
    parser.add_argument("--field", default=None, metavar="A.B",
                        help="print only this field of each message, e.g. truths.0.x_m (samples without it are skipped)")
    parser.add_argument("--pretty", action="store_true", help="one field a line, a header line per sample")
    args = parser.parse_args(argv)
    keys = _keys(parser.prog, args)
    keyexpr = check_key(parser.prog, resolve_key(args.keyexpr, keys))
    path = args.field.split(".") if args.field else []
    kinds = _kinds_on(keyexpr)
    if path and kinds and (why := check_field(kinds, path)) is not None:
        fail(parser.prog, why)
    session = join(parser.prog, args)
    samples: queue.SimpleQueue[tuple[float, zenoh.Sample]] = queue.SimpleQueue()
    sub = _subscribe(parser.prog, session, keyexpr, lambda sample: samples.put((time.time(), sample)))
    stop = threading.Event()
    _stop_on_sigint(stop)
    out = _Out()
    seen = 0
    end = None if args.duration is None else time.monotonic() + args.duration
    while not stop.is_set() and (args.count is None or seen < args.count):
        timeout = 0.1 if end is None else min(0.1, end - time.monotonic())
        if timeout <= 0:
            break
        try:
            arrived_s, sample = samples.get(timeout=timeout)
        except queue.Empty:
            continue
        text = _echo_text(arrived_s, sample, path=path, pretty=args.pretty)
        if text is None:
            continue
        if not out.write(text):
            break
        seen += 1
    sub.undeclare()
    session.close()
    return 0


def _echo_text(arrived_s: float, sample: zenoh.Sample, *, path: list[str], pretty: bool) -> str | None:
    """What mp-echo prints of one sample (None: it lacks the --field)."""
    msg = _decoded(sample)
    if isinstance(msg, str):
        if path:
            return None
        robot, kind, body = None, "?", msg
        value: object = msg
    else:
        robot, kind = robot_time_s(msg), type(msg).__name__
        value = msgspec.to_builtins(msg)
        if path:
            try:
                value = field_of(value, path)
            except KeyError:
                return None
        body = json.dumps(value, ensure_ascii=False, separators=(",", ":"))
    stamp = "t=-" if robot is None else f"t={robot:.3f}"
    if not pretty:
        return f"{_wall_clock(arrived_s)} {stamp} {sample.key_expr} {body}"
    lines = list(pretty_lines(value)) if isinstance(value, (dict, list)) else [_scalar(value)]
    return "\n".join([f"--- {_wall_clock(arrived_s)} {stamp} {sample.key_expr} {kind}", *lines])


# --- mp-hz -------------------------------------------------------------------------------


@dataclass
class KeyStats:
    """Arrivals of one key: the last HZ_WINDOW arrival times and the bytes since the last report."""

    arrivals_s: deque[float] = field(default_factory=lambda: deque(maxlen=HZ_WINDOW))
    bytes_since: int = 0

    def line(self, key: str, *, interval_s: float) -> str:
        """``key: rate Hz, period mean/min/max/std ms, bandwidth (window n)``."""
        times = list(self.arrivals_s)
        bandwidth = human_rate(self.bytes_since / interval_s) if interval_s > 0 else "-"
        if len(times) < 2:
            return f"{key}: 0.0 Hz, {len(times)} sample, period -, {bandwidth} (window {len(times)})"
        periods = [b - a for a, b in zip(times, times[1:])]
        mean = sum(periods) / len(periods)
        std = math.sqrt(sum((p - mean) ** 2 for p in periods) / len(periods))
        rate = 1.0 / mean if mean > 0 else math.inf
        return (f"{key}: {rate:.1f} Hz, period mean {mean * 1e3:.2f} ms, min {min(periods) * 1e3:.2f} ms, "
                f"max {max(periods) * 1e3:.2f} ms, std {std * 1e3:.2f} ms, {bandwidth} (window {len(times)})")


def human_rate(bytes_per_s: float) -> str:
    """Bytes per second in B/s, KiB/s or MiB/s."""
    for unit, size in (("MiB/s", 1 << 20), ("KiB/s", 1 << 10)):
        if bytes_per_s >= size:
            return f"{bytes_per_s / size:.2f} {unit}"
    return f"{bytes_per_s:.0f} B/s"


def hz_main(argv: list[str] | None = None) -> int:
    """mp-hz [KEYEXPR]: rate, period statistics and bandwidth per key, printed every second."""
    parser = key_tool_parser(
        "mp-hz", f"Print, every second, the rate of every key matching a key expression, the mean, min, max and "
        f"standard deviation of its period over the last {HZ_WINDOW} samples, and its bytes per second.",
        default_key=None)
    args = parser.parse_args(argv)
    keys = _keys(parser.prog, args)
    keyexpr = check_key(parser.prog, resolve_key(args.keyexpr, keys))
    session = join(parser.prog, args)
    stats: dict[str, KeyStats] = {}
    lock = threading.Lock()

    def on_sample(sample: zenoh.Sample) -> None:
        now = time.monotonic()
        size = len(sample.payload)
        with lock:
            entry = stats.setdefault(str(sample.key_expr), KeyStats())
            entry.arrivals_s.append(now)
            entry.bytes_since += size

    sub = _subscribe(parser.prog, session, keyexpr, on_sample)
    stop = threading.Event()
    _stop_on_sigint(stop)
    out = _Out()
    start = last = time.monotonic()
    while not stop.wait(1.0):
        now = time.monotonic()
        with lock:
            lines = [entry.line(key, interval_s=now - last) for key, entry in sorted(stats.items())]
            for entry in stats.values():
                entry.bytes_since = 0
        last = now
        if not all(out.write(line) for line in lines):
            break
        if args.duration is not None and now - start >= args.duration:
            break
    sub.undeclare()
    session.close()
    return 0


# --- mp-topics ---------------------------------------------------------------------------


def topics_main(argv: list[str] | None = None) -> int:
    """mp-topics: the robot's keys with their message types and rates (ros2 topic list -t)."""
    parser = argparse.ArgumentParser(
        prog="mp-topics", description="List the robot's keys with their message types, rates and bandwidth, as "
        "heard for --wait seconds, then its named topics not heard (rate 0).")
    parser.add_argument("--wait", type=float, default=2.0, help="seconds to listen (default %(default)s)")
    parser.add_argument("--json", action="store_true", help="one JSON list of {key, types, hz, bytes_per_s}")
    add_zenoh_args(parser, default_connect=(DEFAULT_HUB,), attach=True)
    args = parser.parse_args(argv)
    keys = _keys(parser.prog, args)
    session = join(parser.prog, args)
    heard: dict[str, tuple[int, int, set[str]]] = {}
    lock = threading.Lock()

    def on_sample(sample: zenoh.Sample) -> None:
        encoding = str(sample.encoding)
        name = encoding.split(";", 1)[1] if ";" in encoding else encoding
        with lock:
            count, size, names = heard.get(str(sample.key_expr), (0, 0, set()))
            heard[str(sample.key_expr)] = (count + 1, size + len(sample.payload), names | {name})

    sub = _subscribe(parser.prog, session, keys.all, on_sample)
    time.sleep(max(args.wait, 0.0))
    sub.undeclare()
    session.close()
    with lock:
        rows: list[dict[str, Any]] = [{"key": key, "types": sorted(names), "hz": round(count / args.wait, 2) if args.wait > 0 else None,
                 "bytes_per_s": round(size / args.wait) if args.wait > 0 else None}
                for key, (count, size, names) in sorted(heard.items())]
    for topic in TOPICS.values():
        if keys.topic(topic) not in heard:
            rows.append({"key": keys.topic(topic), "types": [kind.__name__ for kind in topic.carries],
                         "hz": 0.0, "bytes_per_s": 0})
    out = _Out()
    if args.json:
        out.write(json.dumps(rows))
        return 0
    width = max(len(str(row["key"])) for row in rows)
    lines = [f"{'KEY':<{width}}  {'HZ':>8}  {'BYTES/S':>9}  TYPE"]
    lines += [f"{row['key']!s:<{width}}  {row['hz']!s:>8}  {row['bytes_per_s']!s:>9}  {' | '.join(row['types'])}"
              for row in rows]
    all(out.write(line) for line in lines)
    return 0


# --- mp-actors ---------------------------------------------------------------------------


QUERY_TIMEOUT_S = 10.0
"""How long mp-actors waits for the answers to a query: a query ends as soon as every answer is
in, so this bounds only a peer that never answers (a busy machine answers late, not never)."""


def actors_main(argv: list[str] | None = None) -> int:
    """mp-actors: the live actors of a robot, from their liveliness tokens and info queries."""
    parser = argparse.ArgumentParser(prog="mp-actors", description="List the live actors of a robot: a table "
                                     "(actor, pid, samples accepted and rejected, what else it tells) or --json.")
    parser.add_argument("--wait", type=float, default=1.0, help="seconds to wait for tokens (default %(default)s)")
    parser.add_argument("--json", action="store_true", help="one JSON list of what each actor tells about itself")
    add_zenoh_args(parser, default_connect=(DEFAULT_HUB,), attach=True)
    args = parser.parse_args(argv)
    keys = _keys(parser.prog, args)
    session = join(parser.prog, args)
    time.sleep(args.wait)
    names = sorted({actor_of(str(r.ok.key_expr)) for r in session.liveliness().get(keys.alive_all, timeout=QUERY_TIMEOUT_S) if r.ok})
    infos: list[dict[str, Any]] = []
    for name in names:
        info: dict[str, Any] = {"actor": name}
        for reply in session.get(keys.info(name), timeout=QUERY_TIMEOUT_S):
            if reply.ok is not None:
                try:
                    info = {"actor": name, **msgspec.json.decode(reply.ok.payload.to_bytes())}
                except msgspec.DecodeError:
                    pass
        infos.append(info)
    session.close()
    out = _Out()
    if args.json:
        out.write(json.dumps(infos))
        return 0
    if not infos:
        print(f"mp-actors: no live actors under {keys.root}", file=sys.stderr)
        return 0
    all(out.write(line) for line in actor_table(infos))
    return 0


def actor_table(infos: list[dict[str, Any]]) -> list[str]:
    """The lines of mp-actors' table: ACTOR PID ACCEPTED REJECTED, then the other keys as k=v."""
    rows = [[str(info.get("actor", "")), str(info.get("pid", "-")), str(info.get("accepted", "-")),
             str(info.get("rejected", "-")),
             " ".join(f"{k}={json.dumps(v) if isinstance(v, (dict, list)) else v}" for k, v in info.items()
                      if k not in ("actor", "pid", "accepted", "rejected", "by_key"))]
            for info in infos]
    header = ["ACTOR", "PID", "ACCEPTED", "REJECTED", "INFO"]
    widths = [max(len(row[i]) for row in [header, *rows]) for i in range(4)]
    return [("  ".join(cell.ljust(widths[i]) for i, cell in enumerate(row[:4])) + "  " + row[4]).rstrip()
            for row in [header, *rows]]

"""Record a run's Zenoh traffic to MCAP (``mp-record``) and publish it again (``mp-replay``).

mp-record writes every sample on a key expression (default ``mp/**``) to an MCAP file that
Foxglove opens: one JSON channel per key (and message type), whose schema is the message's JSON
schema from msgspec and whose metadata keeps the Zenoh encoding; the log time is the receive
time. Given the run's maze (``--maze``) it also stores the maze file (an attachment, and its
name, dimensions and sha256 as ``metalphoenix.maze`` metadata) and writes the live view's
Foxglove channels beside the samples (``/maze``, ``/robot``, ``/trail``: foxglove.SceneUpdate,
``/pose``: foxglove.FrameTransform, ``/log``: foxglove.Log; stamped with robot time, logged at
the receive time of the sample they come from), so the recording opened in Foxglove shows the
3D scene and the logs, and a viewer of its replay takes the maze from the file. mp-replay publishes a recording back on the same keys with the same encodings, at the
recorded pace, faster, or as fast as possible, so tools and the agent see the same run again.
Both join the network like mp-echo (default: the hub of the newest running launch, else
tcp/127.0.0.1:7447).
Liveliness tokens are not samples: they are neither recorded nor replayed.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import queue
import signal
import struct
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

import msgspec
import zenoh
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from bridge import messages as m
from bridge.cli import add_zenoh_args, endpoints_from_args, key_tool_parser
from bridge.launches import launch_of_hub
from bridge.session import DEFAULT_HUB, Endpoints, zenoh_config
from bridge.prologue import fail, one_line, refuse
from bridge.publisher import matching
from world.dimensions import add_dimension_args
from world.geometry import World, build_world
from world.maze_file import MazeError, load_maze, parse_maze

if TYPE_CHECKING:
    from actors.foxglove.view import RunView

ENCODING_KEY = "zenoh.encoding"
"""Channel metadata entry holding the Zenoh encoding of the channel's samples."""
VIEW_KEY = "metalphoenix.view"
"""Channel metadata entry marking a channel drawn from the samples (not replayed onto Zenoh)."""
MAZE_METADATA = "metalphoenix.maze"
"""Metadata record of a recording's maze: file name, corridor_m, wall_m, sha256 of the text."""
CONNECT_TIMEOUT_S = 10.0
RETRY = {"period_init_ms": 100, "period_max_ms": 500, "period_increase_factor": 2}
"""How often an unreachable connect endpoint is retried."""
SETTLE_S = 2.0
"""After connecting, how long mp-replay waits at most for a subscriber of the recording's first key
(samples published before the network's subscriber declarations arrive would reach nobody)."""


DRAIN_S = 0.3
"""After the last sample, how long mp-replay leaves its session open for what it has queued to go out."""


def json_schema(msg_type: type[m.Message]) -> dict[str, Any]:
    """The JSON schema of a message type as a top-level object (what Foxglove expects).

    msgspec returns ``{"$ref": ..., "$defs": ...}``; the referenced definition is lifted to the
    top and keeps ``$defs`` so that nested structs (e.g. Start's ControllerConfig) still resolve.
    """
    schema = msgspec.json.schema(msg_type)
    defs = schema["$defs"]
    return {**defs[msg_type.__name__], "$defs": defs}


def type_of_encoding(encoding: str) -> type[m.Message] | None:
    """The message type an ``application/json;<Name>`` encoding names, or None."""
    if not encoding.startswith("application/json;"):
        return None
    return m.BY_NAME.get(encoding.split(";", 1)[1])


@dataclass(frozen=True, kw_only=True)
class RecordedMaze:
    """The maze of a recording: the maze file's name and text, and the world's dimensions."""

    name: str
    text: str
    corridor_m: float
    wall_m: float

    @classmethod
    def load(cls, path: Path, *, corridor_m: float, wall_m: float) -> RecordedMaze:
        """A maze file as a recording keeps it; MazeError (one line) if it is not a valid maze."""
        load_maze(path, allow_loops=True)
        return cls(name=path.name, text=path.read_text(encoding="utf-8"), corridor_m=corridor_m, wall_m=wall_m)

    def world(self) -> World:
        """The world the run was in; MazeError/ValueError (one line) for a bad stored maze."""
        maze = parse_maze(self.text, source=self.name, allow_loops=True)
        return build_world(maze, corridor_m=self.corridor_m, wall_m=self.wall_m)


@dataclass(frozen=True, kw_only=True)
class RecordedSample:
    """One sample of a recording: where it was published, how it was encoded, when it arrived."""

    key: str
    encoding: str
    payload: bytes
    log_time_ns: int


class McapRecorder:
    """Writes samples to an MCAP stream, registering a channel per (key, encoding) on first use."""

    def __init__(self, *, stream: IO[bytes], maze: RecordedMaze | None = None) -> None:
        self._writer = Writer(stream, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library="metalphoenix mp-record")
        self._schemas: dict[str, int] = {}
        self._channels: dict[tuple[str, str], int] = {}
        self._last_ns = 0
        self.count = 0
        """How many samples were recorded (the view's drawings not counted)."""
        self._sequence = 0
        self._view: RunView | None = None
        self._view_channels: dict[str, int] = {}
        if maze is not None:
            self._add_maze(maze)

    def _add_maze(self, maze: RecordedMaze) -> None:
        from actors.foxglove.view import CHANNELS, RunView  # the view draws with foxglove-sdk

        data = maze.text.encode("utf-8")
        now_ns = time.time_ns()
        self._writer.add_attachment(create_time=now_ns, log_time=now_ns, name=maze.name, media_type="text/plain", data=data)
        self._writer.add_metadata(MAZE_METADATA, {
            "file": maze.name, "corridor_m": repr(maze.corridor_m), "wall_m": repr(maze.wall_m),
            "sha256": hashlib.sha256(data).hexdigest(),
        })
        self._view = RunView(world=maze.world())
        for channel in CHANNELS:
            if channel.derived:
                schema_id = self._writer.register_schema(name=channel.schema.name, encoding=channel.schema.encoding,
                                                         data=channel.schema.data)
                self._view_channels[channel.topic] = self._writer.register_channel(
                    topic=channel.topic, message_encoding=channel.message_encoding, schema_id=schema_id,
                    metadata={VIEW_KEY: "1"})

    def _schema_id(self, msg_type: type[m.Message] | None) -> int:
        if msg_type is None:
            return 0  # MCAP: no schema
        name = msg_type.__name__
        if name not in self._schemas:
            data = json.dumps(json_schema(msg_type)).encode()
            self._schemas[name] = self._writer.register_schema(name=name, encoding="jsonschema", data=data)
        return self._schemas[name]

    def _channel_id(self, key: str, encoding: str) -> int:
        channel = self._channels.get((key, encoding))
        if channel is None:
            msg_type = type_of_encoding(encoding)
            channel = self._channels[(key, encoding)] = self._writer.register_channel(
                topic=key,
                message_encoding="json" if encoding.startswith("application/json") else encoding,
                schema_id=self._schema_id(msg_type),
                metadata={ENCODING_KEY: encoding},
            )
        return channel

    def add(self, *, key: str, encoding: str, payload: bytes, log_time_ns: int) -> None:
        """Append one sample (and what the view draws of it); log times are made strictly
        increasing so replay keeps the order."""
        self._write(self._channel_id(key, encoding), payload, log_time_ns)
        self.count += 1
        if self._view is None:
            return
        msg_type = type_of_encoding(encoding)
        outputs = []
        if msg_type is not None:
            try:
                outputs = self._view.take(m.decode(payload, msg_type))
            except m.SchemaError:
                pass  # not a valid message: recorded as it came, not drawn
        for out in [*outputs, *self._view.due(log_time_ns / 1e9)]:
            if out.topic in self._view_channels:
                self._write(self._view_channels[out.topic], out.data, log_time_ns)

    def _write(self, channel_id: int, data: bytes, log_time_ns: int) -> None:
        log_time_ns = max(log_time_ns, self._last_ns + 1)
        self._last_ns = log_time_ns
        self._writer.add_message(channel_id=channel_id, log_time=log_time_ns, publish_time=log_time_ns,
                                 data=data, sequence=self._sequence)
        self._sequence += 1

    @property
    def keys(self) -> int:
        """How many distinct keys were recorded."""
        return len({key for key, _ in self._channels})

    def finish(self) -> None:
        """Write the summary and indexes (the file is only complete after this)."""
        self._writer.finish()  # type: ignore[no-untyped-call]  # mcap's Writer.finish is unannotated


def read_recording(path: Path) -> Iterator[RecordedSample]:
    """The samples of an MCAP recording in log-time order; a bad file is a one-line ValueError."""
    try:
        with open(path, "rb") as stream:
            for schema, channel, message in make_reader(stream).iter_messages(log_time_order=True):
                if VIEW_KEY in channel.metadata:
                    continue  # drawn from the samples for Foxglove: not a Zenoh sample
                encoding = channel.metadata.get(ENCODING_KEY)
                if encoding is None:  # an MCAP written by another tool: JSON channels still replay
                    encoding = f"application/json;{schema.name}" if schema is not None else "application/json"
                yield RecordedSample(key=channel.topic, encoding=encoding, payload=message.data,
                                     log_time_ns=message.log_time)
    except (McapError, ValueError, EOFError, struct.error) as exc:
        raise ValueError(f"{path}: not a readable MCAP recording ({exc})") from None


def read_maze(path: Path) -> RecordedMaze | None:
    """The maze a recording holds (None if it holds none); a bad file is a one-line ValueError."""
    try:
        with open(path, "rb") as stream:
            reader = make_reader(stream)
            record = next((r.metadata for r in reader.iter_metadata() if r.name == MAZE_METADATA), None)
            if record is None:
                return None
            text = next((a.data for a in reader.iter_attachments() if a.name == record.get("file")), None)
            if text is None:
                raise ValueError(f"no attachment {record.get('file')!r}")
            return RecordedMaze(name=record["file"], text=text.decode("utf-8"),
                                corridor_m=float(record["corridor_m"]), wall_m=float(record["wall_m"]))
    except (McapError, ValueError, KeyError, EOFError, struct.error) as exc:
        raise ValueError(f"{path}: no readable maze in the recording ({one_line(exc)})") from None


def _session(prog: str, endpoints: Endpoints) -> zenoh.Session:
    """A session that retries its connect endpoints every 0.1-0.5 s (Zenoh's default backs off to
    4 s): mp-record started before launch must catch the run's first messages. The endpoints come
    from endpoints_from_args, which has refused bad options and security files in one line."""
    cfg = zenoh_config(endpoints)
    cfg.insert_json5("connect/retry", json.dumps(RETRY))
    try:
        return zenoh.open(cfg)
    except zenoh.ZError as exc:
        fail(prog, f"cannot open a Zenoh session listening on {', '.join(endpoints.listen) or '-'}: {one_line(exc)}")


def _stop_on_signals() -> threading.Event:
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    return stop


def record_main(argv: list[str] | None = None) -> int:
    """mp-record [--out FILE.mcap] [--duration S] [KEYEXPR]: write Zenoh traffic to MCAP."""
    parser = key_tool_parser("mp-record", "Record every sample on a key expression to an MCAP file (Foxglove opens it).",
                             duration_help="stop after this many seconds (default: on Ctrl-C)")
    parser.add_argument("--out", type=Path, default=None, help="MCAP file to write (default: recording-<time>.mcap here)")
    parser.add_argument("--maze", type=Path, default=None,
                        help="the run's maze file: stored in the recording, with the 3D scene drawn (default: the maze of the launch recorded)")
    add_dimension_args(parser)
    args = parser.parse_args(argv)
    endpoints = endpoints_from_args(args)  # before the file: a bad option leaves no empty recording
    maze_file, corridor_m, wall_m = args.maze, args.corridor_m, args.wall_m
    launch = launch_of_hub(endpoints.connect) if maze_file is None else None
    if launch is not None and launch.maze:
        maze_file, corridor_m, wall_m = Path(launch.maze), launch.corridor_m, launch.wall_m
    maze = None
    if maze_file is not None:
        try:
            maze = RecordedMaze.load(maze_file, corridor_m=corridor_m, wall_m=wall_m)
            maze.world()
        except (MazeError, ValueError, OSError) as exc:
            return refuse(one_line(exc), prog="mp-record")
    out: Path = args.out or Path(f"recording-{time.strftime('%Y%m%d-%H%M%S')}.mcap")
    try:
        stream = open(out, "wb")
    except OSError as exc:
        return refuse(f"cannot write {out}: {exc.strerror}", prog="mp-record")
    stop = _stop_on_signals()
    session = _session("mp-record", endpoints)
    samples: queue.SimpleQueue[RecordedSample] = queue.SimpleQueue()

    def on_sample(sample: zenoh.Sample) -> None:  # on a Zenoh thread: queue only, write below
        if sample.kind == zenoh.SampleKind.PUT:
            samples.put(RecordedSample(key=str(sample.key_expr), encoding=str(sample.encoding),
                                       payload=sample.payload.to_bytes(), log_time_ns=time.time_ns()))

    recorder = McapRecorder(stream=stream, maze=maze)
    sub = session.declare_subscriber(args.keyexpr, on_sample)
    with_maze = f" with the maze {maze_file}" if maze is not None else " (no maze: no 3D scene; --maze FILE adds it)"
    print(f"mp-record: recording {args.keyexpr} to {out}{with_maze} (Ctrl-C to stop)", file=sys.stderr, flush=True)
    deadline = None if args.duration is None else time.monotonic() + args.duration
    try:
        while not stop.is_set() and (deadline is None or time.monotonic() < deadline):
            try:
                sample = samples.get(timeout=0.1)
            except queue.Empty:
                continue
            recorder.add(key=sample.key, encoding=sample.encoding, payload=sample.payload,
                         log_time_ns=sample.log_time_ns)
    finally:
        sub.undeclare()
        while not samples.empty():
            sample = samples.get()
            recorder.add(key=sample.key, encoding=sample.encoding, payload=sample.payload,
                         log_time_ns=sample.log_time_ns)
        recorder.finish()
        stream.close()
        session.close()
    print(f"mp-record: {recorder.count} messages on {recorder.keys} keys written to {out}", file=sys.stderr)
    return 0


def _positive(text: str) -> float:
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"{text} is not a positive factor")
    return value


def replay(session: zenoh.Session, samples: Iterator[RecordedSample], *, speed: float | None,
           stop: threading.Event) -> int:
    """Publish samples on their keys with their encodings; speed None means as fast as possible.

    Publishers block rather than drop under congestion, so a fast replay loses nothing.
    Returns how many samples were published.
    """
    publishers: dict[tuple[str, str], zenoh.Publisher] = {}
    first_ns: int | None = None
    start = time.monotonic()
    count = 0
    for sample in samples:
        if speed is not None:
            if first_ns is None:
                first_ns, start = sample.log_time_ns, time.monotonic()
            delay = start + (sample.log_time_ns - first_ns) / 1e9 / speed - time.monotonic()
            if delay > 0 and stop.wait(delay):
                break
        elif stop.is_set():
            break
        pub = publishers.get((sample.key, sample.encoding))
        if pub is None:
            pub = publishers[(sample.key, sample.encoding)] = session.declare_publisher(
                sample.key, encoding=zenoh.Encoding(sample.encoding),
                congestion_control=zenoh.CongestionControl.BLOCK,
            )
        pub.put(sample.payload)
        count += 1
    for pub in publishers.values():
        pub.undeclare()
    return count


def _await_subscriber(session: zenoh.Session, key: str, stop: threading.Event) -> None:
    """Until a subscriber of key is known to the session, at most SETTLE_S."""
    probe = session.declare_publisher(key)
    try:
        deadline = time.monotonic() + SETTLE_S
        while not matching(probe) and time.monotonic() < deadline:
            if stop.wait(0.01):
                return
    finally:
        probe.undeclare()


def replay_main(argv: list[str] | None = None) -> int:
    """mp-replay FILE.mcap [--speed X | --as-fast-as-possible]: publish a recording on Zenoh."""
    parser = argparse.ArgumentParser(prog="mp-replay", description="Publish an MCAP recording back onto Zenoh on the same keys with the same encodings.")
    parser.add_argument("file", type=Path, help="MCAP file written by mp-record")
    pace = parser.add_mutually_exclusive_group()
    pace.add_argument("--speed", type=_positive, default=1.0, help="playback speed factor (default %(default)s: as recorded)")
    pace.add_argument("--as-fast-as-possible", action="store_true", help="publish without waiting between messages")
    add_zenoh_args(parser, default_connect=(DEFAULT_HUB,), attach=True)
    args = parser.parse_args(argv)
    endpoints = endpoints_from_args(args)
    try:
        next(iter(read_recording(args.file)), None)  # a missing or broken file fails before joining
    except OSError as exc:
        return refuse(f"cannot read {args.file}: {exc.strerror}", prog="mp-replay")
    except ValueError as exc:
        return refuse(exc, prog="mp-replay")
    stop = _stop_on_signals()
    session = _session("mp-replay", endpoints)
    try:
        deadline = time.monotonic() + CONNECT_TIMEOUT_S
        while not (list(session.info.routers_zid()) or list(session.info.peers_zid())):
            if stop.wait(0.02):
                return 130
            if time.monotonic() > deadline:
                print(f"mp-replay: no Zenoh peer reachable within {CONNECT_TIMEOUT_S:.0f} s", file=sys.stderr)
                return 1
        first = next(iter(read_recording(args.file)), None)
        if first is not None:
            _await_subscriber(session, first.key, stop)
        began = time.monotonic()
        count = replay(session, read_recording(args.file), speed=None if args.as_fast_as_possible else args.speed, stop=stop)
        stop.wait(DRAIN_S)
    except ValueError as exc:
        return refuse(exc, prog="mp-replay")
    finally:
        session.close()
    print(f"mp-replay: {count} messages from {args.file} in {time.monotonic() - began:.1f} s", file=sys.stderr)
    return 0

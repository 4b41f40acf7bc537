"""The logger actor: subscribes to every log record of its robot and writes one file each.

It is started first and stopped last by launch; a record it received is on disk before it
exits (files are flushed after every batch of records and on shutdown). Gaps in a component's
sequence numbers are reported, so a lost record never goes unnoticed.

The logger's own records go straight into its own file, never over Zenoh: a record put on a
key the logger itself subscribes to could wait, on the very thread that drains that key, for
room in its own full queue (a flood of junk on the log keys fills it), and the logger would
then hear nothing more.

A file that cannot be written (a full disk, a folder gone) is reported once, in one line naming
it and the OS error; from then on its records are dropped and counted (the count is said once, at
the end), and the logger asks for the run to stop: a run whose records are lost is no run.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import queue
import sys
import threading
from pathlib import Path
from typing import IO, Any

import msgspec

from bridge.actor import Actor
from bridge.dispatch import Rejected
from bridge.keys import Topics, actor_of, check_name
from bridge.publisher import Publisher
from bridge.log_handler import log_record
from bridge.logs import OwnRecordsOnly, passes
from bridge.messages import Abort, LogRecord, NewRun
from actors.logger.format import colour_line, format_line

DRAIN_QUIET_S = 0.15
DRAIN_MAX_S = 0.6
MAX_TIME_S = 2.0**33
"""Log times are seconds since the epoch; beyond this (the year 2242) a record is refused."""
MAX_MESSAGE_CHARS = 64 * 1024
"""The longest message a record writes (a traceback is a few kilobytes); the rest is cut, said so
in the line: no peer fills a log file or the disk with one record."""


class LoggerActor(Actor):
    """Writes ``<folder>/<component>.<ext>`` for every component of the robot.

    With echo, key events (INFO and above) are also printed to the console in colour.
    """

    name = "logger"
    observer = True
    needs_logger = False

    def __init__(self, *, folder: Path, ext: str = "log", echo: bool | None = None, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.folder = folder
        self.ext = ext
        self.echo = sys.stderr.isatty() if echo is None else echo
        self.received: dict[str, int] = {}
        self.written: dict[str, int] = {}
        self.dropped: dict[str, int] = {}
        """Records of a component whose file could not be written (lost in its buffer or after)."""
        self.unwritable: dict[str, str] = {}
        """component -> the OS error its file failed with; its records are dropped from then on."""
        self._unflushed: dict[str, int] = {}
        self._last_seq: dict[str, int] = {}
        self.settled: dict[str, int] = {}
        """component -> the number of its last record on disk (or filtered out, or dropped and
        counted): what a warm robot waits for before it hands a run's result over."""
        self._files: dict[str, IO[str]] = {}
        self._flush_scheduled = False
        self._last_rx = 0.0
        self._stop_pub: Publisher[Abort] | None = None
        self._io = threading.RLock()
        """Held by every file operation: the logger's own records are written on the thread that
        makes them."""
        self._own_pub: Publisher[LogRecord] | None = None
        self._own_queue: queue.SimpleQueue[LogRecord] = queue.SimpleQueue()
        self._early: list[LogRecord] | None = []
        """The logger's own records made before its folder exists (None once it does)."""

    def info(self) -> dict[str, Any]:
        return {**super().info(), "folder": str(self.folder), "received": self.received, "written": self.written,
                "dropped": self.dropped, "settled": self.settled}

    def _setup_logging(self) -> None:
        super()._setup_logging()
        root = logging.getLogger()
        if self._log_handler is not None:  # the logger's records are not published: see the module's doc
            root.removeHandler(self._log_handler)
            self._log_handler.close()
            self._log_handler = None
        root.addHandler(OwnRecords(logger=self))
        # Also published for the robot's viewers, from a thread of their own: a Zenoh thread that
        # logs only queues the record, and never waits on the key it drains. The logger skips
        # them on its subscription (already written).
        self._own_pub = self.publisher(self.keys.log(self.name), (LogRecord,))
        threading.Thread(target=self._publish_own, name="own-records", daemon=True).start()

    def write_own(self, rec: LogRecord) -> None:
        """One of the logger's own records, into its own file at once (any thread)."""
        if not passes(self.severity, rec.level):
            return
        with self._io:
            if self._early is not None:
                self._early.append(rec)
                return
            if self._write(rec.component, format_line(rec) + "\n"):
                self.written[rec.component] = self.written.get(rec.component, 0) + 1
                f = self._files.get(rec.component)
                try:
                    if f is not None:
                        f.flush()
                except OSError as exc:
                    self._failed(rec.component, exc)
                else:
                    self._unflushed[rec.component] = 0
        if self._own_pub is not None:
            self._own_queue.put(rec)

    def _publish_own(self) -> None:
        while True:
            rec = self._own_queue.get()
            if self._own_pub is not None:
                with contextlib.suppress(Exception):  # undeclared at shutdown: the file has the record
                    self._own_pub.put(rec)

    def declare(self) -> None:
        # Before the token: every actor publishes the records it held once it sees the token.
        self.folder.mkdir(parents=True, exist_ok=True)
        with self._io:
            early, self._early = self._early or [], None
        for rec in early:
            self.write_own(rec)
        self.subscribe_keyed(self.keys.logs, LogRecord, self._on_record)
        self.subscribe_topic(Topics.RUN_LOGS, self._on_new_run)

    async def main(self) -> int:
        self._stop_pub = self.topic_publisher(Topics.STOP, block=True)
        await self.stop_requested.wait()
        return 0

    def _on_new_run(self, msg: NewRun) -> None:
        """A warm robot's next run: its records go to the log folder of its run folder."""
        self._flush()
        with self._io:
            for f in self._files.values():
                with contextlib.suppress(OSError):
                    f.close()
            self._files.clear()
            self.unwritable.clear()
            self.folder = Path(msg.log_folder)
            try:
                self.folder.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                self._failed("logger", exc)

    def _path(self, component: str) -> Path:
        return self.folder / f"{component}.{self.ext}"

    def _write(self, component: str, line: str) -> bool:
        """Append a line to a component's file; False (the record counted as dropped) if the file
        failed before or fails now."""
        if component in self.unwritable:
            self.dropped[component] = self.dropped.get(component, 0) + 1
            return False
        try:
            f = self._files.get(component)
            if f is None:
                f = self._files[component] = open(self._path(component), "a", encoding="utf-8")
            f.write(line)
        except OSError as exc:
            self._unflushed[component] = self._unflushed.get(component, 0) + 1
            self._failed(component, exc)
            return False
        self._unflushed[component] = self._unflushed.get(component, 0) + 1
        return True

    def _failed(self, component: str, exc: OSError) -> None:
        """A component's file failed: say so once, drop what its buffer held, ask for the run to stop."""
        reason = exc.strerror or str(exc)
        self.unwritable[component] = reason
        lost = self._unflushed.pop(component, 0)
        self.dropped[component] = self.dropped.get(component, 0) + lost
        self.written[component] = max(0, self.written.get(component, 0) - lost)
        f = self._files.pop(component, None)
        if f is not None:
            with contextlib.suppress(OSError):
                f.close()  # its buffer cannot be written either
        path = self._path(component)
        self.log.error("cannot write %s: %s; its records are dropped from now on", path, reason)
        if len(self.unwritable) == 1 and self._stop_pub is not None:
            self._stop_pub.put(Abort(reason=f"log file not writable: {path}: {reason}"))

    def _on_record(self, key: str, rec: LogRecord) -> None:
        """A record of the component its key names (log/<component>: what the access control lets
        only that actor put), never the one its payload claims."""
        assert self.loop is not None
        self._last_rx = self.loop.time()
        comp = actor_of(key)
        for field, text in (("component", comp), ("component", rec.component), ("levelname", rec.levelname)):
            try:
                check_name(field, text)  # the component names a file: never a path
            except ValueError:
                raise Rejected(f"bad {field}: {text!r} (letters, digits, '_' or '-' only)") from None
        if rec.component != comp:
            raise Rejected(f"bad component: {rec.component!r} on the key of {comp!r}")
        if comp == self.name:
            return  # the logger's own: written when it was made
        if not (math.isfinite(rec.time_s) and 0.0 <= rec.time_s < MAX_TIME_S):
            raise Rejected(f"out of range time_s: {rec.time_s!r} (seconds since the epoch)")
        if len(rec.message) > MAX_MESSAGE_CHARS:
            cut = len(rec.message) - MAX_MESSAGE_CHARS
            rec = msgspec.structs.replace(rec, message=f"{rec.message[:MAX_MESSAGE_CHARS]} [... {cut} characters cut]")
        self.received[comp] = self.received.get(comp, 0) + 1
        last = self._last_seq.get(comp)
        if last is not None and rec.seq > last + 1:
            self._write(comp, f"[logger] records {last + 1}..{rec.seq - 1} of {comp} were not received\n")
        self._last_seq[comp] = max(rec.seq, last or 0)
        if passes(self.severity, rec.level):
            with self._io:
                written = self._write(comp, format_line(rec) + "\n")
                if written:
                    self.written[comp] = self.written.get(comp, 0) + 1
            if written and self.echo and rec.level >= logging.INFO:
                print(colour_line(rec), file=sys.stderr)
        if not self._flush_scheduled:  # once a batch: a filtered record is settled by it too
            self._flush_scheduled = True
            self.loop.call_soon(self._flush)

    def _flush(self) -> None:
        self._flush_scheduled = False
        with self._io:
            for component, f in list(self._files.items()):
                try:
                    f.flush()
                except OSError as exc:
                    self._failed(component, exc)
                else:
                    self._unflushed[component] = 0
            self.settled.update(self._last_seq)

    async def on_stop(self) -> None:
        """Drain: keep receiving until the stream has been quiet a moment, then flush."""
        assert self.loop is not None
        start = self.loop.time()
        while self.loop.time() - start < DRAIN_MAX_S and self.loop.time() - self._last_rx < DRAIN_QUIET_S:
            await asyncio.sleep(0.02)
        self._flush()
        if self.dropped:
            self.log.error("log records dropped, their files could not be written: %s",
                           ", ".join(f"{comp} {n}" for comp, n in sorted(self.dropped.items())))
        with self._io:
            for f in self._files.values():
                with contextlib.suppress(OSError):  # flushed just above: nothing is left to fail
                    f.close()
            self._files.clear()


class OwnRecords(logging.Handler):
    """The logger's own records, numbered like a published component's, written by the logger."""

    def __init__(self, *, logger: LoggerActor) -> None:
        super().__init__(level=logging.NOTSET)
        self.addFilter(OwnRecordsOnly())
        self._logger = logger
        self._seq = 0
        self._lock = threading.Lock()

    def emit(self, record: logging.LogRecord) -> None:
        with self._lock:
            self._seq += 1
            seq = self._seq
        self._logger.write_own(log_record(record, component=self._logger.name, seq=seq))

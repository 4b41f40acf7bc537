"""The logger actor: subscribes to every log record of its robot and writes one file each.

It is started first and stopped last by launch; a record it received is on disk before it
exits (files are flushed after every batch of records and on shutdown). Gaps in a component's
sequence numbers are reported, so a lost record never goes unnoticed.
"""

from __future__ import annotations

import asyncio
import logging
import math
import sys
from pathlib import Path
from typing import IO, Any

from bridge.actor import Actor, Rejected
from bridge.keys import check_name
from bridge.logs import passes
from bridge.messages import LogRecord
from actors.logger.format import colour_line, format_line

DRAIN_QUIET_S = 0.15
DRAIN_MAX_S = 0.6
MAX_TIME_S = 2.0**33
"""Log times are seconds since the epoch; beyond this (the year 2242) a record is refused."""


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
        self._last_seq: dict[str, int] = {}
        self._files: dict[str, IO[str]] = {}
        self._flush_scheduled = False
        self._last_rx = 0.0

    def info(self) -> dict[str, Any]:
        return {**super().info(), "folder": str(self.folder), "received": self.received, "written": self.written}

    def declare(self) -> None:
        # Before the token: every actor publishes the records it held once it sees the token.
        self.folder.mkdir(parents=True, exist_ok=True)
        self.subscribe(self.keys.logs, LogRecord, self._on_record)

    async def main(self) -> int:
        await self.stop_requested.wait()
        return 0

    def _file(self, component: str) -> IO[str]:
        f = self._files.get(component)
        if f is None:
            f = self._files[component] = open(self.folder / f"{component}.{self.ext}", "a", encoding="utf-8")
        return f

    def _on_record(self, rec: LogRecord) -> None:
        assert self.loop is not None
        self._last_rx = self.loop.time()
        comp = rec.component
        for field, text in (("component", comp), ("levelname", rec.levelname)):
            try:
                check_name(field, text)  # the component names a file: never a path
            except ValueError:
                raise Rejected(f"bad {field}: {text!r} (letters, digits, '_' or '-' only)") from None
        if not (math.isfinite(rec.time_s) and 0.0 <= rec.time_s < MAX_TIME_S):
            raise Rejected(f"out of range time_s: {rec.time_s!r} (seconds since the epoch)")
        self.received[comp] = self.received.get(comp, 0) + 1
        last = self._last_seq.get(comp)
        if last is not None and rec.seq > last + 1:
            self._file(comp).write(f"[logger] records {last + 1}..{rec.seq - 1} of {comp} were not received\n")
        self._last_seq[comp] = max(rec.seq, last or 0)
        if not passes(self.severity, rec.level):
            return
        self._file(comp).write(format_line(rec) + "\n")
        self.written[comp] = self.written.get(comp, 0) + 1
        if self.echo and rec.level >= logging.INFO:
            print(colour_line(rec), file=sys.stderr)
        if not self._flush_scheduled:
            self._flush_scheduled = True
            self.loop.call_soon(self._flush)

    def _flush(self) -> None:
        self._flush_scheduled = False
        for f in self._files.values():
            f.flush()

    async def on_stop(self) -> None:
        """Drain: keep receiving until the stream has been quiet a moment, then flush."""
        assert self.loop is not None
        start = self.loop.time()
        while self.loop.time() - start < DRAIN_MAX_S and self.loop.time() - self._last_rx < DRAIN_QUIET_S:
            await asyncio.sleep(0.02)
        for f in self._files.values():
            f.flush()
            f.close()
        self._files.clear()

"""The logging handler of every actor: its records go to the logger actor over Zenoh.

Records are kept until the logger is listening (its liveliness token is seen), so none is lost
at start-up, and while a hot path holds them (``with handler:``), then published in order.
"""

from __future__ import annotations

import logging
import threading
from collections import deque

import zenoh

from bridge import messages as m
from bridge.keys import Keys
from bridge.logs import OwnRecordsOnly


def log_record(record: logging.LogRecord, *, component: str, seq: int) -> m.LogRecord:
    """A logging record as the LogRecord message of component, numbered seq."""
    try:
        text = record.getMessage()
    except Exception:  # a bad format string must not kill the actor
        text = str(record.msg)
    return m.LogRecord(component=component, level=record.levelno, levelname=record.levelname,
                       time_s=record.created, message=text, seq=seq)


class ZenohLogHandler(logging.Handler):
    """Publishes log records to ``<ns>/<robot>/log/<component>``.

    Records are buffered until the logger actor's liveliness token is seen (so none is lost
    to a subscriber that is not there yet) and while a hold is on (``with handler:``, see
    ``Actor.logs_after``), and published in order with congestion control BLOCK.
    """

    def __init__(self, *, session: zenoh.Session, keys: Keys, component: str) -> None:
        super().__init__(level=logging.NOTSET)
        self.addFilter(OwnRecordsOnly())
        self._component = component
        self._pub = session.declare_publisher(
            keys.log(component),
            encoding=zenoh.Encoding(m.encoding_of(m.LogRecord)),
            congestion_control=zenoh.CongestionControl.BLOCK,
        )
        self._pending: deque[m.LogRecord] = deque()
        self._ready = False
        self._held = 0
        self._seq = 0
        self._lock = threading.Lock()
        self._closed = False

    def emit(self, record: logging.LogRecord) -> None:
        with self._lock:
            if self._closed:
                return
            self._seq += 1
            rec = log_record(record, component=self._component, seq=self._seq)
            if self._ready and not self._held:
                self._pub.put(m.encode(rec))
            else:
                self._pending.append(rec)

    def logger_ready(self) -> None:
        """The logger is listening: publish what was buffered, then publish directly (once no hold is on)."""
        with self._lock:
            self._ready = True
            self._publish_pending()

    def __enter__(self) -> None:
        """Hold the records (of every thread) until the block ends: a hot path answers first
        and logs after (``Actor.logs_after``)."""
        with self._lock:
            self._held += 1

    def __exit__(self, *exc: object) -> None:
        with self._lock:
            self._held -= 1
            self._publish_pending()

    def _publish_pending(self, *, held_too: bool = False) -> None:
        if self._ready and (held_too or not self._held) and not self._closed:
            while self._pending:
                self._pub.put(m.encode(self._pending.popleft()))

    @property
    def published(self) -> int:
        return self._seq

    def close(self) -> None:
        """Publish what is still held (the logger is listening), then stop publishing."""
        with self._lock:
            if not self._closed:
                self._publish_pending(held_too=True)  # a frame being answered at shutdown keeps none back
                self._closed = True
                try:
                    self._pub.undeclare()
                except zenoh.ZError:
                    pass
        super().close()

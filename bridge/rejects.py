"""Counting the samples an actor drops, and saying so without flooding its log.

A peer may put junk on a key thousands of times a second. Every drop is counted (per key, for the
``info`` queryable), but a key's drops are logged at most once per ``interval_s``: the first drop
at once, in one line with its reason; the drops that follow within the interval in one line at
its end, with how many there were, of which kinds, and the last reason.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

REJECT_LOG_INTERVAL_S = 1.0
"""At most one line a key per this long about the samples dropped on it."""


@dataclass(kw_only=True)
class _Pending:
    """A key's drops since its last line."""

    last_line_at: float = float("-inf")
    since_line: float = 0.0
    count: int = 0
    kinds: Counter[str] = field(default_factory=Counter)
    reason: str = ""
    timer: threading.Timer | None = None


class RejectCounter:
    """Counts accepted/rejected samples per key and rate-limits the warnings about the rejected."""

    def __init__(self, *, log: logging.Logger, interval_s: float = REJECT_LOG_INTERVAL_S,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.accepted = 0
        self.rejected = 0
        self.by_key: dict[str, list[int]] = {}
        """key -> [accepted, rejected]."""
        self._log = log
        self._interval_s = interval_s
        self._clock = clock
        self._pending: dict[str, _Pending] = {}
        self._lock = threading.Lock()

    def accept(self, key: str) -> None:
        """One sample on key was handled."""
        with self._lock:
            self.accepted += 1
            self.by_key.setdefault(key, [0, 0])[0] += 1

    def snapshot(self) -> dict[str, Any]:
        """{"accepted": n, "rejected": n, "by_key": {key: [accepted, rejected]}} (for info())."""
        with self._lock:
            return {"accepted": self.accepted, "rejected": self.rejected,
                    "by_key": {key: list(pair) for key, pair in self.by_key.items()}}

    def reject(self, key: str, reason: str) -> None:
        """One sample on key was dropped for reason (its kind is the text before the first ':')."""
        now = self._clock()
        with self._lock:
            self.rejected += 1
            self.by_key.setdefault(key, [0, 0])[1] += 1
            state = self._pending.setdefault(key, _Pending())
            if now - state.last_line_at >= self._interval_s and state.count == 0:
                state.last_line_at = now
                line_now = True
            else:
                line_now = False
                if state.count == 0:
                    state.since_line = state.last_line_at
                state.count += 1
                state.kinds[reason.split(":", 1)[0]] += 1
                state.reason = reason
                if state.timer is None:
                    delay = max(0.0, state.last_line_at + self._interval_s - now)
                    state.timer = threading.Timer(delay, self._report, args=(key,))
                    state.timer.daemon = True
                    state.timer.start()
        if line_now:
            self._log.warning("dropped a message on %s: %s", key, reason)

    def flush(self) -> None:
        """Log every key's drops not yet reported (at the end of a run), without waiting."""
        with self._lock:
            keys = [key for key, state in self._pending.items() if state.count]
        for key in keys:
            self._report(key)

    def _report(self, key: str) -> None:
        """The line about a key's drops since its last line, if there were any."""
        now = self._clock()
        with self._lock:
            state = self._pending[key]
            if state.timer is not None and state.timer is not threading.current_thread():
                state.timer.cancel()
            state.timer = None
            if state.count == 0:
                return
            count, kinds, reason = state.count, state.kinds, state.reason
            elapsed = now - state.since_line
            state.count, state.kinds, state.reason = 0, Counter(), ""
            state.last_line_at = now
        if count == 1:
            self._log.warning("dropped a message on %s: %s", key, reason)
            return
        by_kind = ", ".join(f"{n} {kind}" for kind, n in kinds.most_common())
        self._log.warning("dropped %d messages on %s in %.1f s (%s); the last: %s",
                          count, key, elapsed, by_kind, reason)

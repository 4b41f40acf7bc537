"""Stop signals on an event loop, never lost however busy the loop is.

asyncio's ``add_signal_handler`` learns of a signal from the byte Python's C handler writes to
the loop's own wake-up socket, the socket every ``call_soon_threadsafe`` also writes to. A loop
that falls behind a stream of samples handed over from Zenoh's threads can find that socket
full: the signal's byte is then dropped ("Exception ignored when trying to write to the signal
wakeup fd") and the signal never handled. Here the signals have a pipe of their own, which
nothing else writes to.
"""

from __future__ import annotations

import asyncio
import os
import signal
from collections.abc import Callable, Iterable


class SignalPipe:
    """Calls ``callback()`` on ``loop`` once for every delivery of one of ``signals``.

    Main thread only (Python's rule for signal handlers); ``close()`` gives the wake-up file
    descriptor and the signals' handlers back to what they were.
    """

    def __init__(self, *, loop: asyncio.AbstractEventLoop, signals: Iterable[signal.Signals],
                 callback: Callable[[], None]) -> None:
        self._loop = loop
        self._callback = callback
        self._signals = frozenset(int(sig) for sig in signals)
        self._read_fd, self._write_fd = os.pipe()
        os.set_blocking(self._read_fd, False)
        os.set_blocking(self._write_fd, False)
        self._previous_fd = signal.set_wakeup_fd(self._write_fd)
        self._previous = {sig: signal.signal(sig, _wake_only) for sig in self._signals}
        loop.add_reader(self._read_fd, self._on_readable)

    def _on_readable(self) -> None:
        try:
            data = os.read(self._read_fd, 512)
        except BlockingIOError:
            return
        for signum in data:
            if signum in self._signals:
                self._callback()

    def close(self) -> None:
        self._loop.remove_reader(self._read_fd)
        signal.set_wakeup_fd(self._previous_fd)
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        os.close(self._read_fd)
        os.close(self._write_fd)


def _wake_only(_signum: int, _frame: object) -> None:
    """The Python-level handler: the work is done on the loop, woken by the signal's byte."""

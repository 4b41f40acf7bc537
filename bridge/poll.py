"""A subscription taken by a thread of the actor's own, from a Zenoh ring channel.

Zenoh queues samples without taking the GIL, so a thread busy with the physics gets its answer
without a thread switch: the lockstep body takes its wheel commands so.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Generic, TypeVar

import zenoh

from bridge import messages as m
from bridge.dispatch import Dispatcher

M = TypeVar("M", bound=m.Message)

POLL_CAPACITY = 256
"""Samples a polled subscription keeps; when full, the oldest is dropped (Zenoh's thread never waits)."""
_WAKE = b"mp-wake"
"""The attachment of the session-local sample ``Poll.wake`` puts: no message, only a wake-up."""


class Poll(Generic[M]):
    """A subscription whose samples wait in a Zenoh ring channel until a thread takes them.

    ``drain()`` runs the handler on the calling thread for every sample queued (validated and
    counted as for ``Actor.subscribe``); ``wait()`` first blocks, with the GIL released, until a
    sample comes or another thread calls ``wake()``: a thread that needs an answer sleeps
    exactly until it arrives, and one that finds it already there pays no thread switch.
    """

    def __init__(self, *, session: zenoh.Session, dispatcher: Dispatcher, key: str,
                 kinds: tuple[type[M], ...], handler: Callable[[M], None], capacity: int = POLL_CAPACITY) -> None:
        self._session = session
        self._dispatcher = dispatcher
        self._key = key
        self._kinds = kinds
        self._handler = handler
        self._sub = session.declare_subscriber(key, zenoh.handlers.RingChannel(capacity))

    def drain(self) -> None:
        """Handle every sample queued since the last call."""
        while not self._dispatcher.closing and (sample := self._sub.try_recv()) is not None:
            self._take(sample)

    def wait(self) -> None:
        """Block until a sample comes (or a wake), then handle it and everything queued."""
        if not self._dispatcher.closing:
            self._take(self._sub.recv())
            self.drain()

    def wake(self) -> None:
        """Make a ``wait()`` on another thread return (now, or at once when it starts)."""
        if not self._dispatcher.closing:
            self._session.put(self._key, b"", attachment=_WAKE, allowed_destination=zenoh.Locality.SESSION_LOCAL)

    def undeclare(self) -> None:
        self._sub.undeclare()

    def _take(self, sample: zenoh.Sample) -> None:
        attachment = sample.attachment
        if attachment is None or attachment.to_bytes() != _WAKE:
            self._dispatcher.here(self._key, sample.payload.to_bytes(), self._kinds, self._handler)  # an exact key

"""How an actor hands its samples to their handlers: decoded, validated, counted, never raised.

Zenoh's callbacks run on Zenoh's threads. A sample is decoded there, so that a flood of junk is
counted and dropped without ever queueing on the event loop; a valid message is handed to the
loop with ``call_soon_threadsafe``, or handled on the calling thread (``here``). A malformed
payload, or a handler that raises, is counted and logged by the actor's ``RejectCounter``
(rate limited, once per key and kind of fault), never raised into the actor.
"""

from __future__ import annotations

import asyncio
import logging
import threading
from collections.abc import Callable
from typing import TypeVar, TypeVarTuple, Unpack

from bridge import messages as m
from bridge.rejects import RejectCounter

M = TypeVar("M", bound=m.Message)
Ts = TypeVarTuple("Ts")


class Rejected(ValueError):
    """Raised by a handler that refuses a well-typed message (a NaN, a negative distance...):
    the runtime counts and logs it like a malformed one. The message starts with its kind,
    e.g. ``out of range front_m: -1.0``; warnings are rate-limited per key and kind."""


class Dispatcher:
    """One actor's way from a payload to its handler; ``close()`` stops it for good."""

    def __init__(self, *, rejects: RejectCounter, log: logging.Logger) -> None:
        self.rejects = rejects
        self.log = log
        self.loop: asyncio.AbstractEventLoop | None = None
        """The actor's event loop, once it runs."""
        self.closing = False
        self._handling = threading.Lock()
        """Held by handlers running on Zenoh's threads, so that ``close()`` waits for them."""

    def to_loop(self, callback: Callable[[Unpack[Ts]], None], *args: Unpack[Ts]) -> None:
        """From any thread: run callback(*args) on the event loop, unless closing (a sample or a
        liveliness change can still arrive while, or after, the loop closes)."""
        if self.closing or self.loop is None:
            return
        try:
            self.loop.call_soon_threadsafe(callback, *args)
        except RuntimeError:  # the loop closed meanwhile
            pass

    def on_loop(self, key: str, payload: bytes, kinds: tuple[type[M], ...], handler: Callable[[M], None]) -> None:
        """Decode here, handle on the event loop."""
        msg = self.decode(key, payload, kinds)
        if msg is not None:
            self.to_loop(self.handle, key, msg, handler)

    def here(self, key: str, payload: bytes, kinds: tuple[type[M], ...], handler: Callable[[M], None]) -> None:
        """Decode and handle on the calling thread, holding off ``close()`` meanwhile."""
        with self._handling:
            msg = self.decode(key, payload, kinds)
            if msg is not None:
                self.handle(key, msg, handler)

    def decode(self, key: str, payload: bytes, kinds: tuple[type[M], ...]) -> M | None:
        """The message, or None: not one (counted and logged, rate-limited) or closing."""
        if self.closing:
            return None
        try:
            return m.decode_as(payload, kinds)
        except m.SchemaError as exc:
            self.rejects.reject(key, str(exc))
            return None

    def handle(self, key: str, msg: M, handler: Callable[[M], None]) -> None:
        """handler(msg), its refusal or failure counted as a reject of key."""
        if self.closing:
            return  # the session is closing: its publishers may be gone
        try:
            handler(msg)
        except Rejected as exc:
            self.rejects.reject(key, str(exc))
            return
        except Exception as exc:  # counted and rate-limited like a reject: a message cannot flood the log
            self.log.debug("handler for %s failed", key, exc_info=True)
            self.rejects.reject(key, f"handler failed: {type(exc).__name__}: {exc}")
            return
        self.rejects.accept(key)

    def close(self) -> None:
        """No handler runs, or starts, from now on (once those running on other threads end)."""
        with self._handling:
            self.closing = True

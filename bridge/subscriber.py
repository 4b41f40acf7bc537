"""Typed subscriptions on a plain Zenoh session (one that is not an actor's: launch's hub).

Outside bridge/ nobody decodes a sample: ``Latest`` keeps the newest message of a topic,
``Subscription`` hands each valid message to a callback. Malformed payloads are dropped here
(an actor's subscriptions count them instead: bridge.dispatch).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Generic, TypeVar

import zenoh

from bridge import messages as m
from bridge.keys import Keys, Topic

M = TypeVar("M", bound=m.Message)


class Latest(Generic[M]):
    """The newest message of a topic: a ring channel of one, decoded only when read, so a topic
    that changes hundreds of times a second runs no Python per sample."""

    def __init__(self, *, session: zenoh.Session, keys: Keys, topic: Topic[M]) -> None:
        self._topic = topic
        self._sub = session.declare_subscriber(keys.topic(topic), zenoh.handlers.RingChannel(1))

    def take(self) -> M | None:
        """What came since the last call, if anything did and it is a valid message."""
        try:
            sample = self._sub.try_recv()
            return None if sample is None else self._topic.decode(sample.payload.to_bytes())
        except (m.SchemaError, zenoh.ZError):
            return None

    def undeclare(self) -> None:
        self._sub.undeclare()


class Subscription(Generic[M]):
    """handler(msg) for every valid message of kinds on key, on Zenoh's thread (keep it short)."""

    def __init__(self, *, session: zenoh.Session, key: str, kinds: tuple[type[M], ...],
                 handler: Callable[[M], None]) -> None:
        def on_sample(sample: zenoh.Sample) -> None:
            try:
                msg = m.decode_as(sample.payload.to_bytes(), kinds)
            except m.SchemaError:
                return
            handler(msg)

        self._sub = session.declare_subscriber(key, on_sample)

    def undeclare(self) -> None:
        self._sub.undeclare()

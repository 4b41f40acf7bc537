"""A quiet copy of a robot's topics on the hub, decoded only when somebody needs it.

launch keeps one of the run's tree, result, decisions, ground truth and cell map: if the agent
cannot write the results (it died, or was killed mid-write), launch writes them from this copy.
Samples wait in Zenoh ring channels (no Python runs per sample on the hub's threads) and are
moved to lists of raw payloads by one thread a few times a second.
"""

from __future__ import annotations

import threading
from typing import Any

import zenoh

from bridge import messages as m
from bridge.keys import Keys, Topic

DRAIN_PERIOD_S = 0.1
RING_CAPACITY = 65536
"""Samples a topic keeps between drains: far more than a lockstep run sends in DRAIN_PERIOD_S."""


class Tap:
    """Keeps every sample of some topics; ``messages()`` decodes them, in arrival order per topic."""

    def __init__(self, *, keys: Keys, topics: tuple[Topic[Any], ...]) -> None:
        self.keys = keys
        self.topics = topics
        self._subs: dict[str, zenoh.Subscriber[zenoh.handlers.Handler[zenoh.Sample]]] = {}
        self._raw: dict[str, list[bytes]] = {topic.name: [] for topic in topics}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def attach(self, session: zenoh.Session) -> None:
        for topic in self.topics:
            self._subs[topic.name] = session.declare_subscriber(self.keys.topic(topic), zenoh.handlers.RingChannel(RING_CAPACITY))
        self._thread = threading.Thread(target=self._run, name="tap", daemon=True)
        self._thread.start()

    def detach(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)
        self._drain()
        for sub in self._subs.values():
            try:
                sub.undeclare()
            except zenoh.ZError:
                pass
        self._subs.clear()

    def messages(self) -> list[m.Message]:
        """Every valid message kept so far, topic by topic in the order of ``topics``."""
        self._drain()
        with self._lock:
            raw = {topic: list(payloads) for topic, payloads in self._raw.items()}
        out: list[m.Message] = []
        for topic in self.topics:
            for payload in raw[topic.name]:
                try:
                    out.append(topic.decode(payload))
                except m.SchemaError:
                    pass
        return out

    def _run(self) -> None:
        while not self._stop.wait(DRAIN_PERIOD_S):
            self._drain()

    def _drain(self) -> None:
        with self._lock:
            for topic, sub in self._subs.items():
                try:
                    while (sample := sub.try_recv()) is not None:
                        self._raw[topic].append(sample.payload.to_bytes())
                except zenoh.ZError:
                    pass

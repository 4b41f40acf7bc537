"""The actor runtime: one asyncio process, one Zenoh session, typed pub/sub, clean shutdown.

An actor opens its session, declares its liveliness token (``<ns>/<robot>/alive/<name>``),
publishes a heartbeat from its event loop, forwards its ``logging`` records to the logger actor
and runs ``main()``. On SIGINT/SIGTERM it cancels ``main()``, flushes its logs, undeclares and
closes the session within 2 s. Zenoh's callbacks run on Zenoh's threads: every sample is handed
to the loop with ``call_soon_threadsafe`` and decoded there; a malformed payload is logged (rate
limited, once per key and kind of fault) and dropped, never raised into the actor.
"""

from __future__ import annotations

import asyncio
import contextlib
import faulthandler
import functools
import gc
import logging
import os
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Awaitable, Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import zenoh

from bridge import messages as m
from bridge.keys import Keys, TOPICS, actor_of
from bridge.logs import OwnRecordsOnly, threshold
from bridge.rejects import RejectCounter
from bridge.session import Endpoints, open_session
from bridge.watchdog import DUMP_SIGNAL, beat_writer, write_beat

Handler = Callable[[Any], None]

POLL_CAPACITY = 256
"""Samples a polled subscription keeps; when full, the oldest is dropped (Zenoh's thread never waits)."""
BATCH_PERIOD_S = 0.05
"""How often a batched subscription is drained on the event loop."""
BATCH_CAPACITY = 4096
"""Samples a batched subscription keeps between drains (50 ms): far more than a run sends in that time."""
STOP_GRACE_S = 1.5
"""How long main() may take to finish after a stop request before it is cancelled."""
OBSERVER_NICE = 10
"""The nice increment of an observer actor (``Actor.observer``): the CPU goes to the control loop first."""


class Publisher:
    """A declared Zenoh publisher of one message type on one key."""

    def __init__(self, *, pub: zenoh.Publisher) -> None:
        self._pub = pub
        self._encodings: dict[type, zenoh.Encoding] = {}

    def put(self, msg: m.Message) -> None:
        """Encode and publish msg; the encoding names its type (application/json;<Name>)."""
        kind = type(msg)
        encoding = self._encodings.get(kind)
        if encoding is None:
            encoding = self._encodings[kind] = zenoh.Encoding(m.encoding_of(kind))
        self._pub.put(m.encode(msg), encoding=encoding)

    @property
    def matching(self) -> bool:
        """Whether some subscriber (in any process of the network) would receive a put now."""
        return bool(self._pub.matching_status.matching)


class Rejected(ValueError):
    """Raised by a handler that refuses a well-typed message (a NaN, a negative distance...):
    the runtime counts and logs it like a malformed one. The message starts with its kind,
    e.g. ``out of range front_m: -1.0``; warnings are rate-limited per key and kind."""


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
        try:
            text = record.getMessage()
        except Exception:  # a bad format string must not kill the actor
            text = str(record.msg)
        with self._lock:
            if self._closed:
                return
            self._seq += 1
            rec = m.LogRecord(
                component=self._component,
                level=record.levelno,
                levelname=record.levelname,
                time_s=record.created,
                message=text,
                seq=self._seq,
            )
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


class Actor:
    """Base class of every MetalPhoenix actor process. Subclasses implement ``main()``."""

    name: str = "actor"
    """The actor's name: its liveliness token, heartbeat and log component."""
    needs_logger: bool = True
    """Wait (up to logger_wait_s) for the logger actor before publishing log records."""
    stop_grace_s: float = STOP_GRACE_S
    """How long main() may take to finish after a stop request before it is cancelled."""
    observer: bool = False
    """An actor off the control loop (agent, logger, viewers): it runs, Zenoh's threads too, at
    nice +OBSERVER_NICE, so that on a busy machine the body and the controller get the CPU first
    (on 2 cores fewer late answers and a faster Maze_1 run; docs/benchmarks.md)."""

    def __init__(
        self,
        *,
        keys: Keys,
        endpoints: Endpoints,
        severity: str = "mid",
        heartbeat_period_s: float = 0.2,
        logger_wait_s: float = 5.0,
        name: str | None = None,
    ) -> None:
        if name is not None:
            self.name = name
        self.keys = keys
        self.endpoints = endpoints
        self.severity = severity
        self.heartbeat_period_s = heartbeat_period_s
        self.logger_wait_s = logger_wait_s
        self.log = logging.getLogger(self.name)
        self.session: zenoh.Session | None = None
        self.loop: asyncio.AbstractEventLoop | None = None
        self.stop_requested = asyncio.Event()
        self.rejects = RejectCounter(log=self.log)
        self._undeclare: list[Callable[[], None]] = []
        self._log_handler: ZenohLogHandler | None = None
        self._logger_seen = asyncio.Event()
        self._tasks: list[asyncio.Task[Any]] = []
        self._closing = False
        self._dispatching = threading.Lock()
        """Held by handlers running on Zenoh's threads, so that shutdown waits for them."""
        self._results_pool: ThreadPoolExecutor | None = None
        """An observer's one thread at the base priority (``at_base_priority``); None: the loop's default."""

    # --- to override ---------------------------------------------------------------------

    def declare(self) -> None:
        """Subscriptions that must exist before the actor is seen alive: a peer may publish to
        it as soon as its liveliness token appears (the logger's record subscription). Their
        handlers may run before ``main()`` starts."""

    async def main(self) -> int:
        """The actor's work; return the process exit status."""
        await self.stop_requested.wait()
        return 0

    async def on_stop(self) -> None:
        """Called after main() ends or is cancelled, before the session closes (stop motors...)."""

    def info(self) -> dict[str, Any]:
        """What the actor tells about itself on ``<root>/info/<name>`` queries."""
        return {"actor": self.name, "pid": os.getpid(), **self.rejects.snapshot()}

    # --- pub/sub helpers -----------------------------------------------------------------

    def publisher(self, key: str, *, block: bool = False, priority: zenoh.Priority | None = None) -> Publisher:
        """Declare a publisher on key (block=True: never drop under congestion)."""
        assert self.session is not None
        pub = self.session.declare_publisher(
            key,
            congestion_control=zenoh.CongestionControl.BLOCK if block else None,
            express=True,
            priority=priority,
        )
        self._undeclare.append(pub.undeclare)
        return Publisher(pub=pub)

    def topic_publisher(self, topic: str, *, block: bool = False) -> Publisher:
        """A publisher on one of the robot's named topics (bridge.keys.TOPICS)."""
        return self.publisher(self.keys.topic(topic), block=block)

    def subscribe(self, key: str, msg_type: object, handler: Handler, *, in_thread: bool = False,
                  keyed: bool = False) -> None:
        """Call handler(msg) for every valid msg_type sample on key (keyed: handler(key, msg), the
        key the sample came on, which the access control vouches for and a payload cannot).

        By default the handler runs on the event loop (the sample is handed over with
        call_soon_threadsafe). ``in_thread=True`` runs it on Zenoh's callback thread instead:
        the lockstep hot path uses it to save the two loop wake-ups of every round trip; such
        a handler must be short and thread-safe.
        """
        assert self.session is not None and self.loop is not None

        def on_sample(sample: zenoh.Sample) -> None:
            # Decoded here, on Zenoh's thread: a flood of junk is counted and dropped without
            # ever queueing on the event loop (which must keep beating).
            key = str(sample.key_expr)
            msg = self._decode(key, sample.payload.to_bytes(), msg_type)
            if msg is not None:
                self._to_loop(self._handle, key, msg, functools.partial(handler, key) if keyed else handler)

        def on_sample_here(sample: zenoh.Sample) -> None:
            key = str(sample.key_expr)
            self._dispatch_here(key, sample, msg_type, functools.partial(handler, key) if keyed else handler)

        # zenoh-python hands each sample to a Python thread of its own (Callback(indirect=True),
        # the default), so Zenoh's network threads never wait for the GIL or a slow handler.
        # Calling in from the network thread (indirect=False) was no faster (docs/benchmarks.md),
        # so the default stays.
        sub = self.session.declare_subscriber(key, on_sample_here if in_thread else on_sample)
        self._undeclare.append(sub.undeclare)

    def subscribe_topic(self, topic: str, handler: Handler, *, in_thread: bool = False) -> None:
        """Subscribe to one of the robot's named topics with its message type."""
        self.subscribe(self.keys.topic(topic), TOPICS[topic][1], handler, in_thread=in_thread)

    def poll_topic(self, topic: str, handler: Handler, *, capacity: int = POLL_CAPACITY) -> Poll:
        """Subscribe to a named topic through a Zenoh ring channel, taken by the caller's thread.

        Zenoh queues samples without taking the GIL, so a thread busy with the physics gets its
        answer without a thread switch: the lockstep body uses it for its wheel commands.
        """
        assert self.session is not None
        key, msg_type = self.keys.topic(topic), TOPICS[topic][1]
        sub = self.session.declare_subscriber(key, zenoh.handlers.RingChannel(capacity))
        self._undeclare.append(sub.undeclare)
        return Poll(actor=self, sub=sub, key=key, msg_type=msg_type, handler=handler)

    def batch_topic(self, topic: str, handler: Handler) -> Callable[[], None]:
        """Subscribe to a named topic drained on the event loop every BATCH_PERIOD_S; returns ``drain()``.

        For a topic that can come hundreds of times a second (decisions) but is needed in bulk:
        the loop wakes 20 times a second instead of once a sample. Handlers run in arrival order, as for ``subscribe``; call ``drain()``
        to take what is queued at once (before using the results, say).
        """
        drain = self.poll_topic(topic, handler, capacity=BATCH_CAPACITY).drain

        async def drain_every() -> None:
            while True:
                drain()
                await asyncio.sleep(BATCH_PERIOD_S)

        self.spawn(drain_every())
        return drain

    async def first(self, topic: str, *, timeout_s: float, until: Callable[[], bool] = lambda: False) -> m.Message | None:
        """The next valid message on a named topic, or None after timeout_s or once until() is
        true (checked every 50 ms); the subscription ends with the wait."""
        assert self.session is not None and self.loop is not None
        got: asyncio.Future[m.Message] = self.loop.create_future()
        msg_type = TOPICS[topic][1]

        def take(msg: m.Message) -> None:
            if not got.done():
                got.set_result(msg)

        def on_sample(sample: zenoh.Sample) -> None:
            try:
                msg = m.decode(sample.payload.to_bytes(), msg_type)
            except m.SchemaError:
                return  # not the one awaited
            self._to_loop(take, msg)

        sub = self.session.declare_subscriber(self.keys.topic(topic), on_sample)
        deadline = time.monotonic() + timeout_s
        try:
            while not until() and time.monotonic() < deadline:
                try:
                    return await asyncio.wait_for(asyncio.shield(got), min(0.05, max(0.0, deadline - time.monotonic())))
                except asyncio.TimeoutError:
                    pass
            return None
        finally:
            sub.undeclare()

    def _to_loop(self, callback: Callable[..., None], *args: Any) -> None:
        """From a Zenoh thread: run callback(*args) on the event loop, unless the actor is closing
        (a sample or liveliness change can still arrive while, or after, the loop closes)."""
        if self._closing or self.loop is None:
            return
        try:
            self.loop.call_soon_threadsafe(callback, *args)
        except RuntimeError:  # the loop closed meanwhile
            pass

    def _dispatch_here(self, key: str, sample: zenoh.Sample, msg_type: object, handler: Handler) -> None:
        """``_dispatch`` on the calling thread (not the loop), holding off shutdown meanwhile."""
        with self._dispatching:
            self._dispatch(key, sample.payload.to_bytes(), msg_type, handler)

    def _dispatch(self, key: str, payload: bytes, msg_type: object, handler: Handler) -> None:
        msg = self._decode(key, payload, msg_type)
        if msg is not None:
            self._handle(key, msg, handler)

    def _decode(self, key: str, payload: bytes, msg_type: object) -> m.Message | None:
        """The message, or None: not one (counted and logged, rate-limited) or the actor is closing."""
        if self._closing:
            return None
        try:
            return m.decode(payload, msg_type)
        except m.SchemaError as exc:
            self.rejects.reject(key, str(exc))
            return None

    def _handle(self, key: str, msg: m.Message, handler: Handler) -> None:
        if self._closing:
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

    def watch_alive(self, on_change: Callable[[str, bool], None]) -> None:
        """Call on_change(actor, alive) for every liveliness change of this robot's actors."""
        assert self.session is not None and self.loop is not None

        def on_sample(sample: zenoh.Sample) -> None:
            alive = sample.kind == zenoh.SampleKind.PUT
            self._to_loop(on_change, actor_of(str(sample.key_expr)), alive)

        sub = self.session.liveliness().declare_subscriber(self.keys.alive_all, on_sample, history=True)
        self._undeclare.append(sub.undeclare)

    async def query(self, selector: str, *, timeout_s: float = 2.0) -> list[bytes]:
        """Async get(): the payloads of every reply, once the query completes."""
        assert self.session is not None and self.loop is not None
        loop = self.loop
        done: asyncio.Future[list[bytes]] = loop.create_future()
        replies: list[bytes] = []

        def on_reply(reply: zenoh.Reply) -> None:
            if reply.ok is not None:
                replies.append(reply.ok.payload.to_bytes())

        def on_done() -> None:
            loop.call_soon_threadsafe(lambda: done.done() or done.set_result(replies))

        self.session.get(selector, zenoh.handlers.Callback(on_reply, on_done), timeout=timeout_s)
        return await done

    def serve(self, key: str, answer: Callable[[], bytes]) -> None:
        """Answer queries on key with answer() (the Query is dropped at once so get() ends)."""
        assert self.session is not None

        def on_query(query: zenoh.Query) -> None:
            with query:
                query.reply(key, answer(), encoding=zenoh.Encoding.APPLICATION_JSON)

        qbl = self.session.declare_queryable(key, on_query)
        self._undeclare.append(qbl.undeclare)

    # --- lifecycle -----------------------------------------------------------------------

    def request_stop(self) -> None:
        """Ask main() to finish (signal handlers and peers call this)."""
        self.stop_requested.set()

    def spawn(self, coro: Awaitable[Any]) -> asyncio.Task[Any]:
        """Run a background coroutine that is cancelled when the actor stops."""
        task = asyncio.ensure_future(coro)
        self._tasks.append(task)
        return task

    async def _heartbeat(self) -> None:
        # Highest priority: a heartbeat must not queue behind a busy data stream. The beat pipe
        # (bridge.watchdog) tells a supervisor on this machine at once, whatever Zenoh's threads do.
        pub = self.publisher(self.keys.heartbeat(self.name), priority=zenoh.Priority.REAL_TIME)
        beat_fd = beat_writer()
        seq = 0
        while True:
            if beat_fd is not None:
                write_beat(beat_fd)
            pub.put(m.Heartbeat(actor=self.name, seq=seq, period_s=self.heartbeat_period_s))
            seq += 1
            await asyncio.sleep(self.heartbeat_period_s)

    async def at_base_priority(self, func: Callable[..., Any], *args: Any) -> Any:
        """func(*args) on a thread at the priority the actor started with (an observer's other
        threads are niced): for the results a user waits for once the run is over."""
        assert self.loop is not None
        return await self.loop.run_in_executor(self._results_pool, func, *args)

    def logs_after(self) -> contextlib.AbstractContextManager[None]:
        """A block whose log records are published when it ends (every thread's, in order): the
        controller answers a frame first and logs after, so that a logged decision costs the
        body no wait."""
        return self._log_handler if self._log_handler is not None else contextlib.nullcontext()

    def _setup_logging(self) -> None:
        assert self.session is not None
        # A record here carries its message, level and time only: logging need not look up the
        # caller's frame, thread or process for each (the logging HOWTO's "Optimization").
        logging._srcfile = None
        logging.logThreads = logging.logProcesses = logging.logMultiprocessing = False
        self._log_handler = ZenohLogHandler(session=self.session, keys=self.keys, component=self.name)
        root = logging.getLogger()
        root.setLevel(threshold(self.severity))
        root.addHandler(self._log_handler)
        # Warnings and errors also reach stderr, so an actor started alone is never silent.
        console = logging.StreamHandler(sys.stderr)
        console.setLevel(logging.WARNING)
        console.setFormatter(logging.Formatter(f"{self.name}: %(message)s"))
        root.addHandler(console)

        def on_severity(msg: m.LogSeverity) -> None:
            self.severity = msg.severity
            root.setLevel(threshold(msg.severity))

        self.subscribe_topic("severity", on_severity)

        def on_alive(actor: str, alive: bool) -> None:
            if actor == "logger" and alive and self._log_handler is not None:
                self._log_handler.logger_ready()
                self._logger_seen.set()

        self.watch_alive(on_alive)

    async def run(self) -> int:
        """Open the session, run main(), and always clean up. Returns the exit status."""
        if self.observer:
            # One thread stays at the base priority, for the work a user waits for once the run is
            # over (an observer's results): a niced thread may not raise its priority again.
            self._results_pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="results")
            results_tid = self._results_pool.submit(threading.get_native_id).result()
            _nice_every_thread(OBSERVER_NICE, keep=results_tid)  # before the session: Zenoh's threads inherit it
        self.loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            self.loop.add_signal_handler(sig, self.request_stop)
        # A supervisor that finds the loop hung asks where every thread is before it kills it.
        faulthandler.register(DUMP_SIGNAL, file=sys.stderr, all_threads=True)
        self.session = open_session(self.endpoints)
        status = 1
        try:
            self._setup_logging()
            try:
                self.declare()
            except Exception as exc:  # a folder that cannot be made...: one line, no traceback
                self.log.debug("declare() failed", exc_info=True)
                self.log.error("%s failed: %s", self.name, exc)
                return 1
            token = self.session.liveliness().declare_token(self.keys.alive(self.name))
            self._undeclare.insert(0, token.undeclare)
            self.serve(self.keys.info(self.name), lambda: m.msgspec.json.encode(self.info()))
            self.spawn(self._heartbeat())
            if self.needs_logger:
                try:
                    await asyncio.wait_for(self._logger_seen.wait(), self.logger_wait_s)
                except asyncio.TimeoutError:
                    self.log.warning("no logger actor after %.0f s: log records stay local", self.logger_wait_s)
            # What start-up built lives as long as the process: out of the collector's sight, a
            # full collection during a run takes a fraction of a millisecond instead of 15.
            gc.collect()
            gc.freeze()
            status = await self._run_main()
        finally:
            await self._shutdown()
        return status

    async def _run_main(self) -> int:
        main = asyncio.ensure_future(self.main())
        stop = asyncio.ensure_future(self.stop_requested.wait())
        await asyncio.wait({main, stop}, return_when=asyncio.FIRST_COMPLETED)
        if not main.done():
            try:
                return await asyncio.wait_for(main, self.stop_grace_s)
            except asyncio.TimeoutError:
                return 0
            except Exception as exc:
                self.log.error("%s failed while stopping: %s", self.name, exc)
                return 1
        stop.cancel()
        try:
            return main.result()
        except Exception as exc:  # reported in one line; the traceback goes to the log file
            self.log.debug("main() failed", exc_info=True)
            self.log.error("%s failed: %s", self.name, exc)
            return 1

    async def _shutdown(self) -> None:
        try:
            await asyncio.wait_for(self.on_stop(), 0.3)
        except Exception:
            self.log.exception("on_stop failed")
        for task in self._tasks:
            task.cancel()
        await asyncio.gather(*self._tasks, return_exceptions=True)
        if self._log_handler is not None:
            logging.getLogger().removeHandler(self._log_handler)
            if self._logger_seen.is_set():
                self._log_handler.logger_ready()
            self._log_handler.close()
        # The liveliness token first (peers see the actor leave), then the rest newest first, so
        # that subscribers go before the publishers their callbacks use: undeclaring a publisher
        # that a callback on Zenoh's thread is putting on raises RuntimeError ("Already borrowed").
        with self._dispatching:  # no handler runs (or starts) while publishers are undeclared
            self._closing = True
        first, rest = self._undeclare[:1], self._undeclare[1:]
        for undeclare in (*first, *reversed(rest)):
            try:
                undeclare()
            except (zenoh.ZError, RuntimeError):
                pass
        if self.session is not None:
            self.session.close()


class Poll:
    """A subscription whose samples wait in a Zenoh ring channel until a thread takes them.

    ``drain()`` runs the handler on the calling thread for every sample queued (validated and
    counted as for ``Actor.subscribe``); ``wait()`` first blocks, with the GIL released, until a
    sample comes or another thread calls ``wake()``: a thread that needs an answer sleeps
    exactly until it arrives, and one that finds it already there pays no thread switch.
    """

    def __init__(self, *, actor: Actor, sub: zenoh.Subscriber, key: str, msg_type: object, handler: Handler) -> None:
        self._actor = actor
        self._sub = sub
        self._key = key
        self._msg_type = msg_type
        self._handler = handler

    def drain(self) -> None:
        """Handle every sample queued since the last call."""
        while not self._actor._closing and (sample := self._sub.try_recv()) is not None:
            self._take(sample)

    def wait(self) -> None:
        """Block until a sample comes (or a wake), then handle it and everything queued."""
        if not self._actor._closing:
            self._take(self._sub.recv())
            self.drain()

    def wake(self) -> None:
        """Make a ``wait()`` on another thread return (now, or at once when it starts)."""
        session = self._actor.session
        if session is not None and not self._actor._closing:
            session.put(self._key, b"", attachment=_WAKE, allowed_destination=zenoh.Locality.SESSION_LOCAL)

    def _take(self, sample: zenoh.Sample) -> None:
        attachment = sample.attachment
        if attachment is None or attachment.to_bytes() != _WAKE:
            self._actor._dispatch_here(self._key, sample, self._msg_type, self._handler)  # an exact key


_WAKE = b"mp-wake"
"""The attachment of the session-local sample ``Poll.wake`` puts: no message, only a wake-up."""


def _nice_every_thread(increment: int, *, keep: int | None = None) -> None:
    """Lower the priority of the process by increment: of every thread it has but ``keep`` (Linux
    nice is a thread's; numpy's OpenBLAS starts its workers at import) and so of every thread
    they start."""
    target = min(os.getpriority(os.PRIO_PROCESS, 0) + increment, 19)
    os.setpriority(os.PRIO_PROCESS, 0, target)
    try:
        tids = [int(tid) for tid in os.listdir("/proc/self/task") if int(tid) != keep]
    except OSError:  # not Linux: the call above did it for the process
        return
    for tid in tids:
        try:
            os.setpriority(os.PRIO_PROCESS, tid, target)
        except OSError:  # a thread that has just ended
            pass


def run_actor(actor: Actor) -> int:
    """Run an actor to completion in a fresh event loop and return its exit status."""
    return asyncio.run(actor.run())

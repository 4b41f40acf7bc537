"""The actor runtime: one asyncio process, one Zenoh session, typed pub/sub, clean shutdown.

An actor opens its session, declares its liveliness token (``<ns>/<robot>/alive/<name>``),
publishes a heartbeat from its event loop, forwards its ``logging`` records to the logger actor
(bridge.log_handler) and runs ``main()``. On SIGINT/SIGTERM it cancels ``main()``, flushes its
logs, undeclares and closes the session within 2 s. Its subscriptions are typed by their topic
(bridge.keys.Topics) and reach their handlers through bridge.dispatch; its publishers take only
their topic's types (bridge.publisher).
"""

from __future__ import annotations

import asyncio
import contextlib
import faulthandler
import gc
import logging
import os
import signal
import sys
import threading
import time
from collections.abc import Awaitable, Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any, TypeVar

import msgspec
import zenoh

from bridge import messages as m
from bridge.dispatch import Dispatcher
from bridge.keys import Keys, Topic, Topics, actor_of
from bridge.log_handler import ZenohLogHandler
from bridge.logs import threshold
from bridge.poll import POLL_CAPACITY, Poll
from bridge.publisher import Publisher
from bridge.rejects import RejectCounter
from bridge.session import Endpoints, open_session
from bridge.signals import SignalPipe
from bridge.watchdog import DUMP_SIGNAL, beat_writer, write_beat

M = TypeVar("M", bound=m.Message)

BATCH_PERIOD_S = 0.05
"""How often a batched subscription is drained on the event loop."""
BATCH_CAPACITY = 4096
"""Samples a batched subscription keeps between drains (50 ms): far more than a run sends in that time."""
STOP_GRACE_S = 1.5
"""How long main() may take to finish after a stop request before it is cancelled."""
OBSERVER_NICE = 10
"""The nice increment of an observer actor (``Actor.observer``): the CPU goes to the control loop first."""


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
        self._dispatcher = Dispatcher(rejects=self.rejects, log=self.log)
        self._undeclare: list[Callable[[], None]] = []
        self._log_handler: ZenohLogHandler | None = None
        self.robot_time_s: float | None = None
        """The newest robot time this actor knows (its frames' t_s), stamped on its log lines."""
        self._logger_seen = asyncio.Event()
        self._tasks: list[asyncio.Task[Any]] = []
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
        handler = self._log_handler
        return {"actor": self.name, "pid": os.getpid(), "log_seq": 0 if handler is None else handler.published,
                **self.rejects.snapshot()}

    # --- pub/sub helpers -----------------------------------------------------------------

    def publisher(self, key: str, kinds: tuple[type[M], ...], *, block: bool = False,
                  priority: zenoh.Priority | None = None) -> Publisher[M]:
        """Declare a publisher of kinds on key (block=True: never drop under congestion)."""
        assert self.session is not None
        pub = self.session.declare_publisher(
            key,
            congestion_control=zenoh.CongestionControl.BLOCK if block else None,
            express=True,
            priority=priority,
        )
        self._undeclare.append(pub.undeclare)
        return Publisher(pub=pub, key=key, carries=kinds)

    def topic_publisher(self, topic: Topic[M], *, block: bool = False) -> Publisher[M]:
        """A publisher on one of the robot's topics (bridge.keys.Topics), of its types only."""
        return self.publisher(self.keys.topic(topic), topic.carries, block=block)

    def subscribe(self, key: str, kind: type[M], handler: Callable[[M], None], *, in_thread: bool = False) -> None:
        """Call handler(msg) for every valid sample of kind on key.

        By default the handler runs on the event loop (the sample is decoded on Zenoh's thread,
        so a flood of junk is dropped without queueing on the loop, then handed over with
        call_soon_threadsafe). ``in_thread=True`` runs it on Zenoh's callback thread instead:
        the lockstep hot path uses it to save the two loop wake-ups of every round trip; such
        a handler must be short and thread-safe.
        """
        self._subscribe(key, (kind,), lambda _key: handler, in_thread=in_thread)

    def subscribe_keyed(self, key: str, kind: type[M], handler: Callable[[str, M], None]) -> None:
        """``subscribe`` with handler(key, msg): the key the sample came on, which the access
        control vouches for and a payload cannot."""
        self._subscribe(key, (kind,), lambda at: lambda msg: handler(at, msg), in_thread=False)

    def subscribe_topic(self, topic: Topic[M], handler: Callable[[M], None], *, in_thread: bool = False) -> None:
        """``subscribe`` to one of the robot's topics, with its types."""
        self._subscribe(self.keys.topic(topic), topic.carries, lambda _key: handler, in_thread=in_thread)

    def _subscribe(self, key: str, kinds: tuple[type[M], ...], handler_at: Callable[[str], Callable[[M], None]],
                   *, in_thread: bool) -> None:
        """The handler of a sample is handler_at(the key it came on)."""
        assert self.session is not None and self.loop is not None
        take = self._dispatcher.here if in_thread else self._dispatcher.on_loop

        def on_sample(sample: zenoh.Sample) -> None:
            at = str(sample.key_expr)
            take(at, sample.payload.to_bytes(), kinds, handler_at(at))

        # zenoh-python hands each sample to a Python thread of its own (Callback(indirect=True),
        # the default), so Zenoh's network threads never wait for the GIL or a slow handler.
        # Calling in from the network thread (indirect=False) was no faster (docs/benchmarks.md),
        # so the default stays.
        sub = self.session.declare_subscriber(key, on_sample)
        self._undeclare.append(sub.undeclare)

    def poll_topic(self, topic: Topic[M], handler: Callable[[M], None], *, capacity: int = POLL_CAPACITY) -> Poll[M]:
        """Subscribe to a topic through a Zenoh ring channel, taken by the caller's thread (bridge.poll)."""
        assert self.session is not None
        poll = Poll(session=self.session, dispatcher=self._dispatcher, key=self.keys.topic(topic),
                    kinds=topic.carries, handler=handler, capacity=capacity)
        self._undeclare.append(poll.undeclare)
        return poll

    def batch_topic(self, topic: Topic[M], handler: Callable[[M], None]) -> Callable[[], None]:
        """Subscribe to a topic drained on the event loop every BATCH_PERIOD_S; returns ``drain()``.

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

    async def first(self, topic: Topic[M], *, timeout_s: float, until: Callable[[], bool] = lambda: False) -> M | None:
        """The next valid message on a topic, or None after timeout_s or once until() is true
        (checked every 50 ms); the subscription ends with the wait."""
        assert self.session is not None and self.loop is not None
        got: asyncio.Future[M] = self.loop.create_future()

        def take(msg: M) -> None:
            if not got.done():
                got.set_result(msg)

        def on_sample(sample: zenoh.Sample) -> None:
            try:
                msg = topic.decode(sample.payload.to_bytes())
            except m.SchemaError:
                return  # not the one awaited
            self._dispatcher.to_loop(take, msg)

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

    def watch_alive(self, on_change: Callable[[str, bool], None]) -> None:
        """Call on_change(actor, alive) for every liveliness change of this robot's actors."""
        assert self.session is not None and self.loop is not None

        def on_sample(sample: zenoh.Sample) -> None:
            alive = sample.kind == zenoh.SampleKind.PUT
            self._dispatcher.to_loop(on_change, actor_of(str(sample.key_expr)), alive)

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

        def finish() -> None:
            if not done.done():
                done.set_result(replies)

        def on_done() -> None:
            loop.call_soon_threadsafe(finish)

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
        pub = self.publisher(self.keys.heartbeat(self.name), (m.Heartbeat,), priority=zenoh.Priority.REAL_TIME)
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
        self._log_handler = ZenohLogHandler(session=self.session, keys=self.keys, component=self.name,
                                            robot_time=lambda: self.robot_time_s)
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

        self.subscribe_topic(Topics.SEVERITY, on_severity)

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
        self.loop = self._dispatcher.loop = asyncio.get_running_loop()
        signals = SignalPipe(loop=self.loop, signals=(signal.SIGINT, signal.SIGTERM), callback=self.request_stop)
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
            self.serve(self.keys.info(self.name), lambda: msgspec.json.encode(self.info()))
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
            signals.close()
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
        self._dispatcher.close()  # no handler runs (or starts) while publishers are undeclared
        first, rest = self._undeclare[:1], self._undeclare[1:]
        for undeclare in (*first, *reversed(rest)):
            try:
                undeclare()
            except (zenoh.ZError, RuntimeError):
                pass
        if self.session is not None:
            self.session.close()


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

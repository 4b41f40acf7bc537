"""Small actors used only by the tests of the runtime and the supervisor.

``python -m tests.bridge.toy_actors ROLE [options]`` where ROLE is:
- pinger: publishes Frame seq 0..N-1 on the frame topic, waits for each WheelCommand answer;
- ponger: answers every Frame with a WheelCommand of the same seq (left = seq);
- chatter: logs N records at each of TRACE/DEBUG/INFO/WARNING, then waits to be stopped;
- sleeper: does nothing until stopped; with --freeze-after S it blocks its event loop; with
  --busy its loop computes 20 ms at a time, yielding between (a loop with work to do).
- batcher: takes Decision samples in batches (``batch_topic``); on an Abort it drains at once and
  prints what it got: how many, whether in order, on which thread, in how many batches.
- waiter: waits (``first``, up to --exit-after s) for one Frame and prints its seq or "none";
  then waits to be stopped.
- late_controller: alive at once, subscribed to frames; subscribed to control only --subscribe-after
  s after it has seen the agent alive and a frame; prints how long after the agent's "starting
  run" record the first Start reached it, and exits.
- poller: a thread blocked in ``Poll.wait`` on the wheels topic prints the seqs of the commands
  each wait took ("woken" for none); an Abort on the stop topic makes the loop ``wake()`` it; once
  stopped it prints how many samples were rejected.
"""

from __future__ import annotations

import argparse
import asyncio
import logging
import sys
import threading
import time
from typing import Any

from bridge.actor import Actor, run_actor
from bridge.cli import add_actor_args, endpoints_from_args, keys_from_args
from bridge.keys import Topics
from bridge.logs import TRACE
from bridge.messages import Decision, Frame, LogRecord, Start, WheelCommand


class Pinger(Actor):
    def __init__(self, *, count: int, **kw: Any) -> None:
        super().__init__(**kw)
        self.count = count

    async def main(self) -> int:
        pub = self.topic_publisher(Topics.FRAME)
        answers: asyncio.Queue[WheelCommand] = asyncio.Queue()
        self.subscribe_topic(Topics.WHEELS, answers.put_nowait)
        for seq in range(self.count):
            frame = Frame(seq=seq, t_s=seq * 0.05, front_m=None, left_m=0.2, right_m=0.2, yaw_deg=90.0)
            while True:
                pub.put(frame)
                try:
                    cmd = await asyncio.wait_for(answers.get(), 0.2)
                except asyncio.TimeoutError:
                    continue
                if cmd.seq == seq and cmd.left_rad_s == float(seq):
                    break
        print(f"pinger: {self.count} answered, {self.rejects.rejected} rejected", flush=True)
        return 0


class Ponger(Actor):
    async def main(self) -> int:
        pub = self.topic_publisher(Topics.WHEELS)

        def on_frame(frame: Frame) -> None:
            pub.put(WheelCommand(seq=frame.seq, left_rad_s=float(frame.seq), right_rad_s=0.0))

        self.subscribe_topic(Topics.FRAME, on_frame)
        await self.stop_requested.wait()
        print(f"ponger: accepted {self.rejects.accepted} rejected {self.rejects.rejected}", flush=True)
        return 0


class Chatter(Actor):
    def __init__(self, *, count: int, **kw: Any) -> None:
        super().__init__(**kw)
        self.count = count

    async def main(self) -> int:
        for i in range(self.count):
            for level in (TRACE, logging.DEBUG, logging.INFO, logging.WARNING):
                self.log.log(level, "record %d at %s", i, logging.getLevelName(level))
        print("chatter: done", flush=True)
        await self.stop_requested.wait()
        return 0


class Sleeper(Actor):
    def __init__(self, *, freeze_after_s: float | None, exit_after_s: float | None, busy: bool = False, **kw: Any) -> None:
        super().__init__(**kw)
        self.freeze_after_s = freeze_after_s
        self.exit_after_s = exit_after_s
        self.busy = busy

    async def _compute(self) -> None:
        while True:
            end = time.thread_time() + 0.02
            while time.thread_time() < end:
                pass
            await asyncio.sleep(0)

    async def main(self) -> int:
        if self.busy:
            self.spawn(self._compute())
        if self.freeze_after_s is not None:
            await asyncio.sleep(self.freeze_after_s)
            time.sleep(3600)  # a blocked event loop: alive process, no heartbeat
        if self.exit_after_s is not None:
            await asyncio.sleep(self.exit_after_s)
            return 3
        await self.stop_requested.wait()
        return 0


class Batcher(Actor):
    async def main(self) -> int:
        seqs: list[int] = []
        threads: set[int] = set()
        batches = [0, 0.0]  # batches seen, time of the last sample

        def on_decision(decision: Decision) -> None:
            seqs.append(decision.seq)
            threads.add(threading.get_ident())
            now = time.monotonic()
            if now - batches[1] > 0.005:  # drains are 50 ms apart; one drain's samples, microseconds
                batches[0] += 1
            batches[1] = now

        drain = self.batch_topic(Topics.DECISION, on_decision)
        done = asyncio.Event()
        self.subscribe_topic(Topics.STOP, lambda _abort: done.set())
        print("batcher: ready", flush=True)
        await done.wait()
        drain()  # everything queued before the stop request, at once
        in_order = seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
        on_loop = threads == {threading.get_ident()}
        print(f"batcher: {len(seqs)} samples, in order {in_order}, on the loop thread {on_loop}, "
              f"{batches[0]} batches", flush=True)
        return 0


class Waiter(Actor):
    def __init__(self, *, timeout_s: float, **kw: Any) -> None:
        super().__init__(**kw)
        self.timeout_s = timeout_s

    async def main(self) -> int:
        print("waiter: ready", flush=True)
        frame = await self.first(Topics.FRAME, timeout_s=self.timeout_s)
        print(f"waiter: {frame.seq if isinstance(frame, Frame) else 'none'}", flush=True)
        await self.stop_requested.wait()
        return 0


class Poller(Actor):
    async def main(self) -> int:
        got: list[int] = []
        poll = self.poll_topic(Topics.WHEELS, lambda cmd: got.append(cmd.seq))
        done = threading.Event()

        def take() -> None:
            while not done.is_set():
                before = len(got)
                poll.wait()
                print(f"poller: {got[before:] or 'woken'}", flush=True)

        thread = threading.Thread(target=take)
        thread.start()
        self.subscribe_topic(Topics.STOP, lambda _abort: poll.wake())
        print("poller: ready", flush=True)
        await self.stop_requested.wait()
        done.set()
        poll.wake()
        await asyncio.to_thread(thread.join)
        print(f"poller: rejected {self.rejects.rejected}", flush=True)
        return 0


class LateController(Actor):
    def __init__(self, *, subscribe_after_s: float, **kw: Any) -> None:
        super().__init__(**kw)
        self.subscribe_after_s = subscribe_after_s

    async def main(self) -> int:
        assert self.loop is not None
        starting: list[float] = []
        first: asyncio.Future[float] = self.loop.create_future()

        def on_log(record: LogRecord) -> None:
            if record.message.startswith("starting run"):
                starting.append(record.time_s)

        def on_control(cmd: object) -> None:
            if isinstance(cmd, Start) and not first.done():
                first.set_result(time.time())

        framed = asyncio.Event()
        agent_alive = asyncio.Event()
        self.subscribe(self.keys.log("agent"), LogRecord, on_log)
        self.subscribe_topic(Topics.FRAME, lambda frame: framed.set())
        self.watch_alive(lambda actor, alive: agent_alive.set() if actor == "agent" and alive else None)
        await asyncio.wait_for(asyncio.gather(framed.wait(), agent_alive.wait()), 30.0)
        await asyncio.sleep(self.subscribe_after_s)  # an agent that does not wait has sent Start by now
        self.subscribe_topic(Topics.CONTROL, on_control)
        arrived = await asyncio.wait_for(first, 20.0)
        for _ in range(100):
            if starting:
                break
            await asyncio.sleep(0.05)
        print(f"first Start {arrived - starting[0]:.3f} s after the agent's starting run", flush=True)
        return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("role", choices=("pinger", "ponger", "chatter", "sleeper", "batcher", "waiter", "poller",
                                         "late_controller"))
    parser.add_argument("--name", default=None)
    parser.add_argument("--count", type=int, default=10)
    parser.add_argument("--freeze-after", type=float, default=None)
    parser.add_argument("--exit-after", type=float, default=None)
    parser.add_argument("--busy", action="store_true")
    parser.add_argument("--no-logger", action="store_true")
    parser.add_argument("--subscribe-after", type=float, default=1.5)
    parser.add_argument("--spin-first", type=float, default=0.0, help="CPU seconds burnt before starting")
    parser.add_argument("--sleep-first", type=float, default=0.0, help="seconds slept before starting")
    add_actor_args(parser)
    args = parser.parse_args(argv)
    time.sleep(args.sleep_first)
    spin_until = time.thread_time() + args.spin_first
    while time.thread_time() < spin_until:
        pass
    kw = dict(keys=keys_from_args(args), endpoints=endpoints_from_args(args), severity=args.severity,
              name=args.name or args.role, logger_wait_s=0.0 if args.no_logger else 5.0)
    actor: Actor
    if args.role == "pinger":
        actor = Pinger(count=args.count, **kw)
    elif args.role == "ponger":
        actor = Ponger(**kw)
    elif args.role == "chatter":
        actor = Chatter(count=args.count, **kw)
    elif args.role == "batcher":
        actor = Batcher(**kw)
    elif args.role == "poller":
        actor = Poller(**kw)
    elif args.role == "late_controller":
        actor = LateController(subscribe_after_s=args.subscribe_after, **kw)
    elif args.role == "waiter":
        actor = Waiter(timeout_s=args.exit_after or 5.0, **kw)
    else:
        actor = Sleeper(freeze_after_s=args.freeze_after, exit_after_s=args.exit_after, busy=args.busy, **kw)
    return run_actor(actor)


if __name__ == "__main__":
    sys.exit(main())

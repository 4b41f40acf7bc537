"""Stop signals reach a busy loop, and samples handed to a loop keep their order."""

from __future__ import annotations

import asyncio
import logging
import subprocess
import sys
import threading

from bridge.dispatch import Dispatcher
from bridge.rejects import RejectCounter
from tests.conftest import ROOT

FULL_WAKEUP_SOCKET = """
import asyncio, os, signal, threading
from bridge.signals import SignalPipe

async def main():
    loop = asyncio.get_running_loop()
    stopped = asyncio.Event()
    signals = SignalPipe(loop=loop, signals=(signal.SIGTERM,), callback=stopped.set)
    # A stream handed over from other threads while the loop is held up fills the loop's own
    # wake-up socket, the one asyncio's add_signal_handler reads its signals from.
    flood = threading.Thread(target=lambda: [loop.call_soon_threadsafe(int) for _ in range(200_000)])
    flood.start()
    flood.join()
    os.kill(os.getpid(), signal.SIGTERM)
    await asyncio.wait_for(stopped.wait(), 10)
    signals.close()
    print("stopped", signal.getsignal(signal.SIGTERM) == signal.SIG_DFL)

asyncio.run(main())
"""


def test_a_stop_signal_is_handled_when_the_loops_wakeup_socket_is_full() -> None:
    done = subprocess.run([sys.executable, "-c", FULL_WAKEUP_SOCKET], cwd=ROOT, capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.split() == ["stopped", "True"]  # handled once, and the default handler back
    assert "signal wakeup fd" not in done.stderr


def test_samples_handed_over_in_a_burst_run_in_order_behind_one_wakeup() -> None:
    async def main() -> tuple[list[int], int]:
        loop = asyncio.get_running_loop()
        dispatcher = Dispatcher(rejects=RejectCounter(log=logging.getLogger("test")), log=logging.getLogger("test"))
        dispatcher.loop = loop
        wakeups = 0
        original = loop.call_soon_threadsafe

        def counting(callback, *args):  # type: ignore[no-untyped-def]  # the loop's own signature
            nonlocal wakeups
            wakeups += 1
            return original(callback, *args)

        loop.call_soon_threadsafe = counting  # type: ignore[method-assign]  # counts the loop's wake-ups
        seen: list[int] = []
        sender = threading.Thread(target=lambda: [dispatcher.to_loop(seen.append, k) for k in range(1000)])
        sender.start()
        sender.join()  # the loop is held up meanwhile: the whole burst waits for it
        await asyncio.sleep(0)
        await asyncio.sleep(0)
        first = wakeups
        dispatcher.to_loop(seen.append, 1000)
        await asyncio.sleep(0.01)
        return seen, first

    seen, wakeups = asyncio.run(main())
    assert seen == list(range(1001))
    assert wakeups == 1


def test_a_failing_callback_does_not_keep_the_rest_of_its_burst_from_running() -> None:
    async def main() -> tuple[list[int], list[str]]:
        loop = asyncio.get_running_loop()
        failures: list[str] = []
        loop.set_exception_handler(lambda _loop, context: failures.append(str(context["exception"])))
        dispatcher = Dispatcher(rejects=RejectCounter(log=logging.getLogger("test")), log=logging.getLogger("test"))
        dispatcher.loop = loop
        seen: list[int] = []

        def fail(k: int) -> None:
            raise ValueError(f"bad {k}")

        for k in range(3):
            dispatcher.to_loop(fail if k == 1 else seen.append, k)
        await asyncio.sleep(0.01)
        return seen, failures

    assert asyncio.run(main()) == ([0, 2], ["bad 1"])

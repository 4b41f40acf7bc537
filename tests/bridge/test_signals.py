"""Stop signals reach a loop however far behind its wake-ups it is."""

from __future__ import annotations

import subprocess
import sys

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

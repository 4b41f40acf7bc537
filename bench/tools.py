"""The inspection tools against a publisher of known rate, each beside a baseline of the same run.

- mp-hz's rate ÷ the rate the publisher kept (its own count over its own clock);
- mp-echo's time to its first line ÷ a bare Zenoh subscriber's (a plain ``python -c`` process
  that opens a session and prints the first sample), both started the same way, alternated;
- mp-echo against an endpoint where nothing listens: seconds to its exit, ÷ the time it allows
  for a hub to answer (tools.HUB_WAIT_S).

    python -m bench.tools [--rounds 3] [--rate-hz 50]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

import zenoh

from bridge import messages as m
from bridge import prologue
from bridge.keys import Keys
from bridge.session import Endpoints, free_loopback_endpoint, open_session
from bridge.tools import HUB_WAIT_S

BIN = Path(sys.executable).parent
BARE = ("import sys, zenoh; c = zenoh.Config(); "
        "c.insert_json5('connect/endpoints', '[\"' + sys.argv[1] + '\"]'); "
        "c.insert_json5('scouting/multicast/enabled', 'false'); "
        "s = zenoh.open(c); r = s.declare_subscriber(sys.argv[2]).recv(); print(r.key_expr, flush=True); s.close()")
"""The baseline: the least a Python process does to print one sample of a key."""


def _publish(hub: zenoh.Session, key: str, rate_hz: float, stop: threading.Event, sent: list[float]) -> None:
    frame = m.encode(m.Frame(seq=1, t_s=0.0, front_m=None, left_m=0.2, right_m=0.2, yaw_deg=90.0))
    encoding = zenoh.Encoding(m.encoding_of(m.Frame))
    period = 1.0 / rate_hz
    next_at = time.monotonic()
    while not stop.is_set():
        hub.put(key, frame, encoding=encoding)
        sent.append(time.monotonic())
        next_at += period
        time.sleep(max(0.0, next_at - time.monotonic()))


def _first_line_s(argv: list[str]) -> float:
    started = time.monotonic()
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    assert proc.stdout is not None
    proc.stdout.readline()
    elapsed = time.monotonic() - started
    proc.kill()
    proc.wait()
    return elapsed


def main(argv: list[str] | None = None) -> int:
    parser = prologue.parser("python -m bench.tools", __doc__)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--rate-hz", type=float, default=50.0)
    args = parser.parse_args(argv)
    endpoint = free_loopback_endpoint()
    keys = Keys(robot="benchtools")
    key = keys.topic("frame")
    hub = open_session(Endpoints(mode="router", listen=(endpoint,)))
    stop = threading.Event()
    sent: list[float] = []
    publisher = threading.Thread(target=_publish, args=(hub, key, args.rate_hz, stop, sent), daemon=True)
    publisher.start()
    try:
        echo: list[float] = []
        bare: list[float] = []
        hz_ratio: list[float] = []
        dead: list[float] = []
        for _ in range(args.rounds):
            echo.append(_first_line_s([str(BIN / "mp-echo"), "frame", "--robot", keys.robot, "--connect", endpoint]))
            bare.append(_first_line_s([sys.executable, "-c", BARE, endpoint, key]))
            before = len(sent)
            done = subprocess.run([str(BIN / "mp-hz"), "frame", "--robot", keys.robot, "--connect", endpoint,
                                   "--duration", "3"], capture_output=True, text=True, timeout=60)
            window = sent[before:]
            kept = (len(window) - 1) / (window[-1] - window[0])
            reported = float(done.stdout.strip().splitlines()[-1].split(": ")[1].split()[0])
            hz_ratio.append(reported / kept)
            started = time.monotonic()
            subprocess.run([str(BIN / "mp-echo"), "--connect", free_loopback_endpoint()], capture_output=True,
                           timeout=60)
            dead.append(time.monotonic() - started)
    finally:
        stop.set()
        publisher.join()
        hub.close()
    ratio = [e / b for e, b in zip(echo, bare)]
    print(f"mp-hz rate / publisher's kept rate: median {statistics.median(hz_ratio):.3f} "
          f"(min {min(hz_ratio):.3f}, max {max(hz_ratio):.3f}) at {args.rate_hz:g} Hz")
    print(f"mp-echo first line: median {statistics.median(echo):.2f} s; bare Zenoh subscriber "
          f"{statistics.median(bare):.2f} s; ratio median {statistics.median(ratio):.2f}")
    print(f"mp-echo, no hub: exit after median {statistics.median(dead):.2f} s (max {max(dead):.2f} s), "
          f"{statistics.median(dead) / HUB_WAIT_S:.2f} x the {HUB_WAIT_S:g} s it waits for a hub")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""What the subprotocol proxy adds to the Foxglove live view: latency and burst time per message.

One foxglove-sdk server and one ``SubprotocolProxy`` in front of it; two websocket clients
subscribed to the same channel at once, one straight to the server (``foxglove.sdk.v1``, the
baseline measured in the same run) and one through the proxy (``foxglove.websocket.v1``). Every
message is received by both, so the two see the same load. Prints median and p99 latency from
``Channel.log`` to receipt for each, the time of a burst, and the ratios proxied / direct.

    python -m bench.foxglove_proxy [--count 2000] [--bytes 2000]
"""

from __future__ import annotations

import argparse
import asyncio
import base64
import json
import os
import socket
import statistics
import struct
import threading
import time

import foxglove

from actors.foxglove.subprotocols import LEGACY, SDK, SubprotocolProxy
from bridge import prologue

HOST = "127.0.0.1"
PACE_S = 0.001
"""Between two messages of the latency run: one message in flight, not a queue."""


class Reader:
    """A websocket client that subscribes to the first advertised channel and notes when each
    message (numbered in its first 4 bytes) arrives."""

    def __init__(self, *, port: int, subprotocol: str) -> None:
        self.sock = socket.create_connection((HOST, port), timeout=10)
        self.file = self.sock.makefile("rb")
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall((f"GET / HTTP/1.1\r\nHost: {HOST}:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                           f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n"
                           f"Sec-WebSocket-Protocol: {subprotocol}\r\n\r\n").encode())
        if b" 101 " not in self.file.readline():
            raise RuntimeError(f"{subprotocol}: the server refused the upgrade")
        while self.file.readline() not in (b"\r\n", b""):
            pass
        self.arrivals: dict[int, float] = {}

    def frame(self) -> tuple[int, bytes]:
        b1, b2 = self.file.read(2)
        n = b2 & 0x7F
        if n == 126:
            (n,) = struct.unpack(">H", self.file.read(2))
        elif n == 127:
            (n,) = struct.unpack(">Q", self.file.read(8))
        return b1 & 0x0F, self.file.read(n)

    def subscribe(self) -> None:
        while True:
            opcode, payload = self.frame()
            if opcode == 1 and (msg := json.loads(payload))["op"] == "advertise":
                break
        data = json.dumps({"op": "subscribe", "subscriptions": [{"id": 1, "channelId": msg["channels"][0]["id"]}]}).encode()
        mask = os.urandom(4)
        self.sock.sendall(bytes([0x81, 0x80 | len(data)]) + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(data)))

    def read_until(self, last: int) -> None:
        while last not in self.arrivals:
            opcode, payload = self.frame()
            if opcode == 2 and payload[0] == 1:  # messageData: opcode, u32 subscription, u64 time, data
                self.arrivals[struct.unpack_from("<I", payload, 13)[0]] = time.perf_counter()


def _percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


def main(argv: list[str] | None = None) -> int:
    parser = prologue.parser("python -m bench.foxglove_proxy", __doc__)
    parser.add_argument("--count", type=int, default=2000, help="messages of the latency run and of the burst")
    parser.add_argument("--bytes", type=int, default=2000, help="payload size (a robot SceneUpdate is about 1-2 kB)")
    args = parser.parse_args(argv)
    loop = asyncio.new_event_loop()
    threading.Thread(target=loop.run_forever, daemon=True).start()
    context = foxglove.Context()
    server = foxglove.start_server(name="bench", host=HOST, port=0, context=context)
    proxy = SubprotocolProxy(host=HOST, upstream_port=server.port)
    asyncio.run_coroutine_threadsafe(proxy.start(port=0, default_port=0), loop).result()
    channel = foxglove.Channel("/bench", schema=foxglove.Schema(name="bench", encoding="", data=b""), message_encoding="bytes", context=context)
    readers = {"direct": Reader(port=server.port, subprotocol=SDK), "proxied": Reader(port=proxy.port, subprotocol=LEGACY)}
    for reader in readers.values():
        reader.subscribe()
    time.sleep(0.5)  # the subscriptions reach the server
    padding = bytes(max(args.bytes - 4, 0))
    sent: dict[int, float] = {}

    def run(first: int, count: int, pace_s: float) -> None:
        threads = [threading.Thread(target=r.read_until, args=(first + count - 1,)) for r in readers.values()]
        for thread in threads:
            thread.start()
        for seq in range(first, first + count):
            sent[seq] = time.perf_counter()
            channel.log(struct.pack("<I", seq) + padding)
            if pace_s:
                time.sleep(pace_s)
        for thread in threads:
            thread.join()

    run(0, args.count, PACE_S)
    latency = {name: [(r.arrivals[s] - sent[s]) * 1e6 for s in range(args.count)] for name, r in readers.items()}
    burst_start = time.perf_counter()
    run(args.count, args.count, 0.0)
    burst = {name: (r.arrivals[2 * args.count - 1] - burst_start) * 1e3 for name, r in readers.items()}
    for name in readers:
        print(f"{name:8s} latency median {statistics.median(latency[name]):7.0f} us  p99 {_percentile(latency[name], 0.99):7.0f} us"
              f"  burst of {args.count} x {args.bytes} B {burst[name]:7.1f} ms")
    print(f"proxied / direct: median latency {statistics.median(latency['proxied']) / statistics.median(latency['direct']):.2f}"
          f"  p99 {_percentile(latency['proxied'], 0.99) / _percentile(latency['direct'], 0.99):.2f}"
          f"  burst {burst['proxied'] / burst['direct']:.2f}")
    for reader in readers.values():
        reader.sock.sendall(bytes([0x88, 0x80]) + os.urandom(4))  # close frame, masked, no body
        reader.file.close()
        reader.sock.close()
    time.sleep(0.2)  # the close frames pass the proxy before it stops
    asyncio.run_coroutine_threadsafe(proxy.stop(), loop).result()
    server.stop()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

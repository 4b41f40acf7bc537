"""The Foxglove actor over real Zenoh and a real websocket: channels, forwarded messages, loopback."""

from __future__ import annotations

import base64
import json
import os
import socket
import struct
import subprocess
import threading
from collections.abc import Callable, Iterator

import msgspec
import psutil
import pytest
import zenoh

from world.robot_model import FREENOVE_4WD
from actors.foxglove.scene import maze_update, sensor_rays
from bridge import messages as m
from bridge.keys import Keys
from tests.conftest import MAZE_1, wait_for
from world.geometry import build_world
from world.maze_file import load_maze


class WsClient:
    """The least websocket client that speaks the Foxglove protocol (no websocket package needed)."""

    def __init__(self, port: int, subprotocol: str = "foxglove.sdk.v1") -> None:
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=5)
        self.rfile = self.sock.makefile("rb")
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall(
            f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
            f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\nSec-WebSocket-Protocol: {subprotocol}\r\n\r\n".encode()
        )
        status = self.rfile.readline()
        assert b" 101 " in status, status
        self.headers: dict[str, str] = {}
        while (line := self.rfile.readline()) not in (b"\r\n", b""):
            name, _, value = line.decode().partition(":")
            self.headers[name.strip().lower()] = value.strip()

    def recv(self) -> tuple[int, bytes]:
        """The next data frame: (opcode, payload); server frames are unmasked."""
        while True:
            b1, b2 = self.rfile.read(2)
            n = b2 & 0x7F
            if n == 126:
                (n,) = struct.unpack(">H", self.rfile.read(2))
            elif n == 127:
                (n,) = struct.unpack(">Q", self.rfile.read(8))
            payload = self.rfile.read(n)
            if b1 & 0x0F in (1, 2):
                return b1 & 0x0F, payload

    def recv_json(self, op: str) -> dict:
        while True:
            opcode, payload = self.recv()
            if opcode == 1 and (msg := json.loads(payload))["op"] == op:
                return msg

    def recv_message(self, subscription: int) -> bytes:
        """The payload of the next messageData frame (opcode 1, u32 id, u64 time) of a subscription."""
        while True:
            opcode, payload = self.recv()
            if opcode == 2 and payload[0] == 1 and struct.unpack_from("<I", payload, 1)[0] == subscription:
                return payload[13:]

    def send_json(self, msg: dict) -> None:
        data = json.dumps(msg).encode()
        mask = os.urandom(4)
        header = bytes([0x81, 0x80 | len(data)]) if len(data) < 126 else bytes([0x81, 0x80 | 126]) + struct.pack(">H", len(data))
        self.sock.sendall(header + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(data)))

    def close(self) -> None:
        self.rfile.close()
        self.sock.close()


def actor_url(hub: zenoh.Session, keys: Keys) -> str | None:
    for reply in hub.get(f"{keys.root}/info/foxglove", timeout=1.0):
        if reply.ok is not None:
            return msgspec.json.decode(reply.ok.payload.to_bytes()).get("url")
    return None


@pytest.fixture
def foxglove_actor(hub: zenoh.Session, keys: Keys, spawn: Callable[..., subprocess.Popen[str]]) -> Iterator[tuple[subprocess.Popen[str], int]]:
    proc = spawn("actors.foxglove", "--maze", str(MAZE_1), "--port", "0")
    url: str | None = None

    def serving() -> bool:
        nonlocal url
        url = actor_url(hub, keys)
        return url is not None or proc.poll() is not None

    assert wait_for(serving, timeout_s=15)
    assert url is not None and proc.poll() is None, proc.stderr.read() if proc.poll() is not None else ""
    assert url.startswith("ws://127.0.0.1:")
    yield proc, int(url.rsplit(":", 1)[1])


def test_the_actor_advertises_the_scene_pose_and_decision_channels_and_forwards_decisions(
    hub: zenoh.Session, keys: Keys, foxglove_actor: tuple[subprocess.Popen[str], int],
) -> None:
    _, port = foxglove_actor
    client = WsClient(port)
    try:
        assert client.recv_json("serverInfo")["name"] == f"MetalPhoenix {keys.root}"
        channels = {c["topic"]: c for c in client.recv_json("advertise")["channels"]}
        assert {t: c["schemaName"] for t, c in channels.items()} == {
            "/maze": "foxglove.SceneUpdate", "/robot": "foxglove.SceneUpdate", "/trail": "foxglove.SceneUpdate",
            "/pose": "foxglove.FrameTransform", "/log": "foxglove.Log",
            "/frame": "Frame", "/wheels": "WheelCommand", "/decision": "Decision", "/tree": "TreeSnapshot",
        }
        decision_schema = json.loads(channels["/decision"]["schema"])
        assert channels["/decision"]["encoding"] == "json" and decision_schema["type"] == "object"
        assert set(decision_schema["required"]) >= {"seq", "chosen", "node", "candidates"}

        client.send_json({"op": "subscribe", "subscriptions": [
            {"id": 1, "channelId": channels["/maze"]["id"]}, {"id": 2, "channelId": channels["/decision"]["id"]},
        ]})
        # The maze is re-sent every second, so a client that joins late still gets all of it.
        assert client.recv_message(1) == maze_update(build_world(load_maze(MAZE_1))).encode()

        decision = m.Decision(seq=7, t_s=0.35, mode="EXPLORING", state="RUNNING", position="CORRIDOR",
                              candidates=[("ROTATE", "WEST")], chosen=("ROTATE", "WEST"), node="R_n3")
        pub = hub.declare_publisher(keys.topic("decision"), encoding=zenoh.Encoding(m.encoding_of(m.Decision)))
        assert wait_for(lambda: pub.matching_status.matching, timeout_s=5)
        pub.put(m.encode(decision))
        assert m.decode(client.recv_message(2), m.Decision) == decision
        pub.undeclare()
    finally:
        client.close()


def test_truth_and_frames_become_the_pose_and_the_robot_rays(
    hub: zenoh.Session, keys: Keys, foxglove_actor: tuple[subprocess.Popen[str], int],
) -> None:
    _, port = foxglove_actor
    client = WsClient(port)
    try:
        channels = {c["topic"]: c["id"] for c in client.recv_json("advertise")["channels"]}
        client.send_json({"op": "subscribe", "subscriptions": [
            {"id": 1, "channelId": channels["/pose"]}, {"id": 2, "channelId": channels["/robot"]}]})
        truth = m.Truth(seq=3, t_s=0.15, x_m=1.25, y_m=2.5, yaw_deg=90.0, distance_m=0.1, contacts=0, in_contact=False)
        frame = m.Frame(seq=3, t_s=0.15, front_m=0.21, left_m=None, right_m=0.1, yaw_deg=90.0)
        truths = hub.declare_publisher(keys.topic("truth"), encoding=zenoh.Encoding(m.encoding_of(m.TruthBatch)))
        frames = hub.declare_publisher(keys.topic("frame"), encoding=zenoh.Encoding(m.encoding_of(m.Frame)))
        assert wait_for(lambda: truths.matching_status.matching and frames.matching_status.matching, timeout_s=5)
        # Sent as a stream is, again and again: the server drops what comes before it has taken the
        # client's subscription, and nothing tells the client when that is.
        received = threading.Event()

        def stream() -> None:
            while not received.wait(0.1):
                truths.put(m.encode(m.TruthBatch(truths=[truth])))
                frames.put(m.encode(frame))

        streamer = threading.Thread(target=stream, daemon=True)
        streamer.start()
        try:
            # Protobuf stores doubles as 8 little-endian bytes: the pose and the ray ends are in the payloads.
            pose = client.recv_message(1)
            assert struct.pack("<d", 1.25) in pose and struct.pack("<d", 2.5) in pose
            front = next(r for r in sensor_rays(frame, FREENOVE_4WD) if r.name == "front")
            front_end = struct.pack("<d", front.end_xy[0])
            while front_end not in client.recv_message(2):  # a redraw may come between truth and frame
                pass
        finally:
            received.set()
            streamer.join()
        truths.undeclare()
        frames.undeclare()
    finally:
        client.close()


@pytest.mark.parametrize("subprotocol", ["foxglove.websocket.v1", "foxglove.sdk.v1"])
def test_either_subprotocol_is_answered_with_itself_and_speaks_the_same_protocol(
    keys: Keys, foxglove_actor: tuple[subprocess.Popen[str], int], subprotocol: str,
) -> None:
    _, port = foxglove_actor
    client = WsClient(port, subprotocol)
    try:
        assert client.headers["sec-websocket-protocol"] == subprotocol
        assert client.recv_json("serverInfo")["name"] == f"MetalPhoenix {keys.root}"
        channels = {c["topic"]: c["id"] for c in client.recv_json("advertise")["channels"]}
        client.send_json({"op": "subscribe", "subscriptions": [{"id": 5, "channelId": channels["/maze"]}]})
        assert client.recv_message(5) == maze_update(build_world(load_maze(MAZE_1))).encode()
    finally:
        client.close()


def test_another_subprotocol_is_refused(foxglove_actor: tuple[subprocess.Popen[str], int]) -> None:
    _, port = foxglove_actor
    with socket.create_connection(("127.0.0.1", port), timeout=5) as sock:
        sock.sendall(f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                     "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n"
                     "Sec-WebSocket-Protocol: mqtt\r\n\r\n".encode())
        assert sock.makefile("rb").readline().startswith(b"HTTP/1.1 400")


def test_the_actor_listens_on_loopback_only(foxglove_actor: tuple[subprocess.Popen[str], int]) -> None:
    proc, port = foxglove_actor
    listening = [c.laddr for c in psutil.Process(proc.pid).net_connections(kind="inet") if c.status == psutil.CONN_LISTEN]
    assert port in {addr.port for addr in listening}
    assert {addr.ip for addr in listening} == {"127.0.0.1"}


def test_a_busy_port_is_a_one_line_error(hub: zenoh.Session, spawn: Callable[..., subprocess.Popen[str]]) -> None:
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        proc = spawn("actors.foxglove", "--maze", str(MAZE_1), "--port", str(port))
        _, err = proc.communicate(timeout=15)
    assert proc.returncode == 1
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and f"cannot serve Foxglove on 127.0.0.1:{port}" in lines[0] and "Traceback" not in err

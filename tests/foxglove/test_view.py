"""RunView (what Foxglove is sent of a run) and the subprotocol renaming of the proxy."""

from __future__ import annotations

import struct

from actors.foxglove.scene import maze_update
from actors.foxglove.subprotocols import LEGACY, SDK, offered, renamed
from actors.foxglove.view import MAZE_PERIOD_S, TRAIL_STEP_M, RunView
from bridge import messages as m
from tests.conftest import MAZE_1
from tests.foxglove.protobuf import stamp_seconds
from world.enums import State
from world.geometry import build_world
from world.maze_file import load_maze


def view() -> RunView:
    return RunView(world=build_world(load_maze(MAZE_1)))


def truth(seq: int, t_s: float, x_m: float, y_m: float = 0.5) -> m.Truth:
    return m.Truth(seq=seq, t_s=t_s, x_m=x_m, y_m=y_m, yaw_deg=0.0, distance_m=0.0, contacts=0, in_contact=False)


def decision(seq: int, t_s: float, *, state: str, node: str) -> m.Decision:
    return m.Decision(seq=seq, t_s=t_s, mode="EXPLORING", state=state, position="CORRIDOR",
                      candidates=[("ROTATE", "WEST")], chosen=("ROTATE", "WEST"), node=node)


def test_json_channels_and_logs_carry_robot_time_not_wall_time() -> None:
    v = view()
    frame = m.Frame(seq=30, t_s=1.5, front_m=0.2, left_m=None, right_m=0.1, yaw_deg=0.0)
    [out] = v.take(frame)
    assert out.topic == "/frame" and out.t_ns == 1_500_000_000 and m.decode(out.data, m.Frame) == frame
    [wheels] = v.take(m.WheelCommand(seq=30, left_rad_s=2.0, right_rad_s=-2.0))
    assert wheels.topic == "/wheels" and wheels.t_ns == 1_500_000_000
    v.take(m.TruthBatch(truths=[truth(61, 3.05, 0.5)]))
    record = m.LogRecord(component="controller", level=30, levelname="WARNING", time_s=1.8e9, message="balance")
    [log] = v.take(record)
    assert log.topic == "/log" and log.t_ns == 3_050_000_000
    assert stamp_seconds(log.data) == 3 and b"balance" in log.data and b"controller" in log.data


def test_the_maze_comes_every_period_and_the_robot_only_when_it_moved() -> None:
    v = view()
    assert [o.topic for o in v.due(0.0)] == ["/maze"]
    assert v.due(0.0)[0:1] == [] and v.due(MAZE_PERIOD_S / 2) == []
    assert v.due(MAZE_PERIOD_S)[0].data == maze_update(v.world).encode()
    v.take(m.TruthBatch(truths=[truth(1, 0.05, 1.25)]))
    outs = {o.topic: o for o in v.due(MAZE_PERIOD_S + 0.01)}
    assert set(outs) == {"/pose", "/robot", "/trail"}
    assert struct.pack("<d", 1.25) in outs["/pose"].data and stamp_seconds(outs["/pose"].data) == 0
    assert v.due(MAZE_PERIOD_S + 0.02) == []  # nothing moved since


def test_the_trail_grows_with_the_path_and_shows_each_sensed_node_with_its_name() -> None:
    v = view()
    v.due(0.0)
    v.take(m.TruthBatch(truths=[truth(k, k * 0.05, 0.5 + k * TRAIL_STEP_M / 4) for k in range(9)]))
    v.take(decision(8, 0.4, state=State.SENSING.value, node="root"))
    v.take(decision(9, 0.45, state=State.RUNNING.value, node="M_n1"))
    v.take(m.TruthBatch(truths=[truth(9, 0.45, 0.9)]))
    v.take(decision(9, 0.45, state=State.SENSING.value, node="M_n1"))
    v.take(m.TreeSnapshot(seq=9, t_s=0.45, tree_dict={"root": {"M_n1": "(M , N , D)"}},
                          number_of_nodes=2, number_of_dead_end=1, current="M_n1"))
    [trail] = [o for o in v.due(1.0) if o.topic == "/trail"]
    # Nine truths 5 mm apart: a point of the trail every 2 cm of them, then the jump to 0.9 m.
    assert struct.pack("<d", 0.5) in trail.data and struct.pack("<d", 0.9) in trail.data
    assert struct.pack("<d", 0.5 + 4 * TRAIL_STEP_M / 4) in trail.data
    assert struct.pack("<d", 0.5 + TRAIL_STEP_M / 4) not in trail.data
    assert b"root" in trail.data and b"M_n1" in trail.data


def test_a_legacy_upgrade_is_renamed_both_ways_and_an_sdk_one_is_left_alone() -> None:
    request = (b"GET / HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\n"
               b"Sec-WebSocket-Protocol: foxglove.websocket.v1, other\r\n\r\n")
    assert offered(request) == [LEGACY, "other"]
    forwarded = renamed(request, old=LEGACY, new=SDK)
    assert offered(forwarded) == [SDK, "other"] and forwarded.endswith(b"\r\n\r\n")
    answer = b"HTTP/1.1 101 Switching Protocols\r\nsec-websocket-protocol: foxglove.sdk.v1\r\n\r\n"
    assert offered(renamed(answer, old=SDK, new=LEGACY)) == [LEGACY]
    both = b"GET / HTTP/1.1\r\nSec-WebSocket-Protocol: foxglove.websocket.v1\r\nSec-WebSocket-Protocol: foxglove.sdk.v1\r\n\r\n"
    assert offered(both) == [LEGACY, SDK]

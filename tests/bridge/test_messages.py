"""The wire format: every message round-trips, a wrong schema version is refused clearly."""

from __future__ import annotations

import msgspec
import pytest

from bridge import messages as m

SAMPLES: list[m.Message] = [
    m.Frame(seq=3, t_s=0.15, front_m=None, left_m=0.16, right_m=0.2, yaw_deg=90.0, gate=False),
    m.WheelCommand(seq=3, left_rad_s=8.0, right_rad_s=8.0),
    m.Truth(seq=3, t_s=0.15, x_m=1.0, y_m=2.0, yaw_deg=-90.0, distance_m=3.5, contacts=0, in_contact=False),
    m.Decision(seq=3, t_s=0.15, mode="EXPLORING", state="SENSING", position="JUNCTION",
               candidates=[("ROTATE", "WEST"), ("RUN", "NORTH")], chosen=("RUN", "NORTH"), node="M_n2"),
    m.TreeSnapshot(seq=3, t_s=0.15, tree_dict={"root": {"M_n2": "(M , N , O)"}, "M_n2": {}},
                   number_of_nodes=2, number_of_dead_end=0, current="M_n2"),
    m.RunResult(solved=True, failure=None, t_s=10.0, number_of_nodes=2, number_of_dead_end=0, tree_dict={},
                trajectory=["NORTH"], performed_com_actions=[("START", None), ("RUN", "NORTH")],
                rotations=0, balance_events=0, cycles=20),
    m.Start(config=m.ControllerConfig(priority_list=["SOUTH", "WEST", "EAST", "NORTH"]), run_id="r1"),
    m.Configure(config=m.ControllerConfig(speed=9.0)),
    m.Abort(reason="body died"),
    m.LogRecord(component="body", level=20, levelname="INFO", time_s=1.0, message="hi", seq=1),
    m.Heartbeat(actor="body", seq=1, period_s=0.2),
]


@pytest.mark.parametrize("msg", SAMPLES, ids=lambda msg: type(msg).__name__)
def test_round_trip_and_encoding_name(msg: m.Message) -> None:
    payload = m.encode(msg)
    assert m.decode(payload, type(msg)) == msg
    assert m.decode_any(payload, m.encoding_of(type(msg))) == msg
    assert m.encoding_of(type(msg)) == f"application/json;{type(msg).__name__}"
    assert msgspec.json.decode(payload)["type"] == type(msg).__name__


def test_every_message_is_frozen() -> None:
    frame = SAMPLES[0]
    with pytest.raises(AttributeError):
        frame.seq = 4  # type: ignore[misc]


def test_newer_schema_version_is_refused_with_a_clear_error() -> None:
    raw = msgspec.json.decode(m.encode(SAMPLES[0]))
    raw["v"] = m.SCHEMA_VERSION + 1
    with pytest.raises(m.SchemaError, match=r"schema version 2.*speaks 1"):
        m.decode(msgspec.json.encode(raw), m.Frame)


def test_newer_command_kind_is_refused_not_misread() -> None:
    payload = b'{"type":"Teleport","v":2,"x":1}'
    with pytest.raises(m.SchemaError, match="schema version 2"):
        m.decode(payload, m.AgentCommand)
    with pytest.raises(m.SchemaError, match="invalid message"):
        m.decode(b'{"type":"Teleport","v":1}', m.AgentCommand)


@pytest.mark.parametrize("payload", [b"", b"\xff\x00", b"[1,2", b'{"type":"Frame"}', b'{"type":"Frame","seq":"x"}'])
def test_malformed_payloads_raise_schema_error(payload: bytes) -> None:
    with pytest.raises(m.SchemaError) as info:
        m.decode(payload, m.Frame)
    assert "\n" not in str(info.value)


def test_commands_are_a_tagged_union() -> None:
    for cmd in SAMPLES[6:9]:
        assert m.decode(m.encode(cmd), m.AgentCommand) == cmd


DEEP = b"[" * 1000
"""1 KB of opening brackets: deeper than the parser's recursion limit."""
DEEP_INSIDE = b'{"type":"WheelCommand","seq":1,"left_rad_s":1.0,"right_rad_s":1.0,"extra":' + b"[" * 1000 + b"]" * 1000 + b"}"
"""A valid wheel command with a deeply nested unknown field, which the typed parser skips by recursion."""
JUNK_10MB = bytes(range(256)) * (10 * 1024 * 1024 // 256)
WRONG_TYPES = [
    b'{"type":"WheelCommand","seq":"1","left_rad_s":1.0,"right_rad_s":1.0}',
    b'{"type":"WheelCommand","seq":1,"left_rad_s":"fast","right_rad_s":1.0}',
    b'{"type":"WheelCommand","seq":1,"left_rad_s":[1.0],"right_rad_s":1.0}',
    b'{"type":"WheelCommand","seq":1,"left_rad_s":1.0,"right_rad_s":1.0,"v":true}',
    b'{"type":"WheelCommand","seq":1,"left_rad_s":1.0,"right_rad_s":1.0,"v":"1"}',
    b'{"type":"Frame","seq":1,"t_s":0.0,"front_m":null,"left_m":null,"right_m":null,"yaw_deg":0.0}',
    b'{"type":"Abort","reason":"\xff\xfe"}',
    b"null", b"1", b'"WheelCommand"', b"[]", b"{}",
]


@pytest.mark.parametrize("msg_type", [m.WheelCommand, m.AgentCommand, m.RunResult, m._ANY],
                         ids=["WheelCommand", "AgentCommand", "RunResult", "any"])
@pytest.mark.parametrize("payload", [DEEP, b'{"v":' + DEEP, DEEP_INSIDE], ids=["brackets", "in-v", "in-field"])
def test_nesting_too_deep_is_a_schema_error_not_a_recursion_error(payload: bytes, msg_type: object) -> None:
    with pytest.raises(m.SchemaError) as info:
        m.decode(payload, msg_type)
    assert "\n" not in str(info.value)


def test_a_deep_field_hides_no_version() -> None:
    """A payload of another schema version says so, even with a field the parser cannot descend."""
    with pytest.raises(m.SchemaError, match="nested too deep"):
        m.decode(DEEP_INSIDE.replace(b'"seq":1', b'"v":2,"seq":1'), m.WheelCommand)
    with pytest.raises(m.SchemaError, match="schema version 2 on the wire"):
        m.decode(b'{"type":"WheelCommand","v":2,"seq":1}', m.WheelCommand)


def test_a_payload_over_the_cap_is_refused_before_it_is_parsed() -> None:
    valid_but_huge = m.encode(m.Abort(reason="x" * m.MAX_PAYLOAD_BYTES))
    for payload in (JUNK_10MB, valid_but_huge):
        with pytest.raises(m.SchemaError, match=rf"payload too large: {len(payload)} bytes \(at most {m.MAX_PAYLOAD_BYTES}\)"):
            m.decode(payload, m.Abort)
    at_cap = m.Abort(reason="x" * (m.MAX_PAYLOAD_BYTES - len(m.encode(m.Abort(reason="")))))
    assert len(m.encode(at_cap)) == m.MAX_PAYLOAD_BYTES and m.decode(m.encode(at_cap), m.Abort) == at_cap


@pytest.mark.parametrize("payload", WRONG_TYPES)
def test_wrong_types_and_bad_utf8_are_schema_errors(payload: bytes) -> None:
    with pytest.raises(m.SchemaError) as info:
        m.decode(payload, m.WheelCommand)
    assert "\n" not in str(info.value)


def test_the_cap_is_far_above_the_largest_message_a_run_sends() -> None:
    """The tree and result of a 64 x 64 maze explored cell by cell (4096 nodes, four actions a
    cell) stay well under the cap: no real message is ever refused for its size."""
    tree = {f"L_n{k}": {f"L_n{k + 1}": "(L , W , E)", f"DE_n{k + 5000}": "(DE , N , S)"} for k in range(4096)}
    result = m.RunResult(solved=True, failure=None, t_s=3600.0, number_of_nodes=8192, number_of_dead_end=4096,
                         tree_dict=tree, trajectory=[f"L_n{k}" for k in range(8192)],
                         performed_com_actions=[("ROTATE", "NORTH")] * 16384, rotations=8192,
                         balance_events=0, cycles=72000)
    assert len(m.encode(result)) < m.MAX_PAYLOAD_BYTES / 2
    assert m.decode(m.encode(result), m.RunResult) == result

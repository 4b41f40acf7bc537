"""Malformed traffic on every key the actors subscribe to, against the four running actors.

Hypothesis publishes random bytes, random JSON, messages of the wrong type, of another schema
version, with a field of the wrong type, and well-typed messages with values no body or
controller can produce (negative, huge or non-finite distances and speeds, path-like log
components). No actor dies, the run goes on, each bad message is counted as rejected by every
actor that subscribes to its key (the ``info`` queryable), each kind of fault is logged once
(at most one line a key a second, with the count), and no frame refused for its values is ever answered with a wheel command.
"""

from __future__ import annotations

import json
import math
import re
import time
from pathlib import Path
from typing import Any

import msgspec
import zenoh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from world.robot_model import FREENOVE_4WD
from actors.controller.core import Controller
from bridge import messages as m
from bridge.keys import Keys
from bridge.rejects import REJECT_LOG_INTERVAL_S
from tests.conftest import MAZE_1, ROOT, alive_tokens, wait_for

SAMPLES: dict[type[m.Message], m.Message] = {
    m.Frame: m.Frame(seq=1, t_s=0.05, front_m=0.3, left_m=0.16, right_m=None, yaw_deg=90.0),
    m.WheelCommand: m.WheelCommand(seq=1, left_rad_s=8.0, right_rad_s=8.0),
    m.Truth: m.Truth(seq=1, t_s=0.05, x_m=1.0, y_m=2.0, yaw_deg=90.0, distance_m=0.1, contacts=0, in_contact=False),
    m.TruthBatch: m.TruthBatch(truths=[m.Truth(seq=1, t_s=0.05, x_m=1.0, y_m=2.0, yaw_deg=90.0, distance_m=0.1,
                                               contacts=0, in_contact=False)]),
    m.Decision: m.Decision(seq=1, t_s=0.05, mode="EXPLORING", state="SENSING", position="JUNCTION",
                           candidates=[("RUN", "NORTH")], chosen=("RUN", "NORTH"), node="root"),
    m.TreeSnapshot: m.TreeSnapshot(seq=1, t_s=0.05, tree_dict={"root": {}}, number_of_nodes=1,
                                   number_of_dead_end=0, current="root"),
    m.RunResult: m.RunResult(solved=False, failure="x", t_s=1.0, number_of_nodes=1, number_of_dead_end=0,
                             tree_dict={}, trajectory=[], performed_com_actions=[], rotations=0,
                             balance_events=0, cycles=1),
    m.Start: m.Start(config=m.ControllerConfig(), run_id="fuzz"),
    m.Configure: m.Configure(config=m.ControllerConfig()),
    m.Abort: m.Abort(reason="fuzz"),
    m.LogRecord: m.LogRecord(component="fuzz", level=20, levelname="INFO", time_s=1.7e9, message="fuzz", seq=1),
    m.LogSeverity: m.LogSeverity(severity="mid"),
    m.Heartbeat: m.Heartbeat(actor="fuzz", seq=1, period_s=0.2),
}
FUZZ_SEQ = 10**8
"""Frames the fuzzer sends carry seq >= this: a wheel command answering one would show."""

# topic -> (key suffix under the robot, the message types accepted there, the actors subscribed)
TARGETS: dict[str, tuple[str, tuple[type[m.Message], ...], tuple[str, ...]]] = {
    "frame": ("body/frame", (m.Frame,), ("controller",)),
    "wheels": ("controller/wheels", (m.WheelCommand,), ("body",)),
    "control": ("agent/control", (m.Start, m.Configure, m.Abort), ("controller",)),
    "severity": ("agent/severity", (m.LogSeverity,), ("logger", "body", "controller", "agent")),
    "stop": ("launch/stop", (m.Abort,), ("agent",)),
    "truth": ("body/truth", (m.TruthBatch,), ("agent",)),
    "decision": ("controller/decision", (m.Decision,), ("agent",)),
    "tree": ("controller/tree", (m.TreeSnapshot,), ("agent",)),
    "result": ("controller/result", (m.RunResult,), ("agent",)),
    "log": ("log/fuzz", (m.LogRecord,), ("logger",)),
}


def _raw(msg: m.Message) -> dict[str, Any]:
    return msgspec.json.decode(m.encode(msg))


def _bad_number(*, lo: float, hi: float) -> st.SearchStrategy[float]:
    """Finite floats outside [lo, hi] (JSON cannot carry NaN or infinity: those are malformed)."""
    return st.floats(max_value=lo, exclude_max=True, allow_nan=False, allow_infinity=False) | st.floats(
        min_value=hi, exclude_min=True, allow_nan=False, allow_infinity=False)


_NOT_A_NAME = st.text(max_size=12).filter(lambda s: not s or not all(c.isalnum() or c in "_-" for c in s)
                                          or not s.isascii())


def out_of_range(topic: str) -> st.SearchStrategy[bytes] | None:
    """Well-typed payloads with impossible values, for the keys whose consumers check values."""
    if topic == "frame":
        distance = _bad_number(lo=0.0, hi=10.0)
        base = _raw(SAMPLES[m.Frame]) | {"seq": FUZZ_SEQ}
        fields = st.one_of(
            st.tuples(st.sampled_from(["front_m", "left_m", "right_m"]), distance),
            st.tuples(st.just("yaw_deg"), _bad_number(lo=-360.0, hi=360.0)),
            st.tuples(st.just("t_s"), st.floats(max_value=-1e-6, allow_nan=False, allow_infinity=False)),
            st.tuples(st.just("seq"), st.integers(max_value=-1)),
        )
        return fields.map(lambda fv: msgspec.json.encode(base | {fv[0]: fv[1]}))
    if topic == "wheels":
        base = _raw(SAMPLES[m.WheelCommand])
        speed = _bad_number(lo=-30.0, hi=30.0)
        return st.tuples(st.sampled_from(["left_rad_s", "right_rad_s"]), speed).map(
            lambda fv: msgspec.json.encode(base | {fv[0]: fv[1]}))
    if topic == "log":
        base = _raw(SAMPLES[m.LogRecord])
        fields = st.one_of(
            st.tuples(st.sampled_from(["component", "levelname"]), st.sampled_from(["../../evil", "a/b", ""]) | _NOT_A_NAME),
            st.tuples(st.just("time_s"), _bad_number(lo=0.0, hi=2.0**33)),
        )
        return fields.map(lambda fv: msgspec.json.encode(base | {fv[0]: fv[1]}))
    return None


def bad_payloads(topic: str) -> st.SearchStrategy[bytes]:
    """Payloads that no actor subscribed to the topic may accept."""
    accepted = TARGETS[topic][1]
    others = [msg for typ, msg in SAMPLES.items() if typ not in accepted]
    own = [SAMPLES[typ] for typ in accepted]
    json_values = st.recursive(
        st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=8),
        lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=4),
        max_leaves=8,
    )

    def wrong_field(msg: m.Message, data: st.DataObject) -> bytes:
        raw = _raw(msg)
        name = data.draw(st.sampled_from(sorted(k for k in raw if k not in ("type", "v"))))
        raw[name] = 5 if isinstance(raw[name], dict) else {"x": [1]}
        return msgspec.json.encode(raw)

    strategies = [
        st.binary(max_size=64),
        json_values.map(msgspec.json.encode),
        st.sampled_from(others).map(m.encode),
        st.tuples(st.sampled_from(own), st.sampled_from([0, 2, 99])).map(
            lambda mv: msgspec.json.encode(_raw(mv[0]) | {"v": mv[1]})),
        st.tuples(st.sampled_from(own), st.data()).map(lambda md: wrong_field(*md)),
        st.sampled_from(own).map(lambda msg: m.encode(msg)[:-1]),  # truncated JSON
        st.sampled_from(own).map(lambda msg: m.encode(msg).replace(b"1", b"NaN", 1)),
    ]
    extra = out_of_range(topic)
    if extra is not None:
        strategies.append(extra)
    return st.one_of(strategies)


KNOWN_BAD: list[tuple[str, bytes]] = [
    ("frame", msgspec.json.encode(_raw(SAMPLES[m.Frame]) | {"seq": FUZZ_SEQ, "front_m": -0.05})),
    ("frame", msgspec.json.encode(_raw(SAMPLES[m.Frame]) | {"seq": FUZZ_SEQ + 1, "yaw_deg": 1e300})),
    ("frame", m.encode(SAMPLES[m.Frame]).replace(b'"yaw_deg":90.0', b'"yaw_deg":NaN')),
    ("frame", m.encode(SAMPLES[m.Frame]).replace(b'"yaw_deg":90.0', b'"yaw_deg":1e999')),
    ("wheels", msgspec.json.encode(_raw(SAMPLES[m.WheelCommand]) | {"left_rad_s": 1e6})),
    ("wheels", m.encode(SAMPLES[m.WheelCommand]).replace(b"8.0", b"Infinity", 1)),
    ("log", msgspec.json.encode(_raw(SAMPLES[m.LogRecord]) | {"component": "../../evil"})),
    ("log", msgspec.json.encode(_raw(SAMPLES[m.LogRecord]) | {"time_s": -1.0})),
]


def _info(session: zenoh.Session, keys: Keys, actor: str) -> dict[str, Any]:
    replies = [r.ok for r in session.get(f"{keys.root}/info/{actor}", timeout=2.0) if r.ok is not None]
    assert replies, f"no info from {actor}"
    return json.loads(replies[0].payload.to_bytes())


def _rejected(info: dict[str, Any], key: str) -> int:
    return info.get("by_key", {}).get(key, [0, 0])[1]


def test_malformed_traffic_is_counted_logged_once_a_second_per_key_and_never_kills_an_actor(
        spawn, hub: zenoh.Session, keys: Keys, tmp_path: Path) -> None:
    warnings: list[m.LogRecord] = []
    wheels: list[bytes] = []
    decisions: list[float] = []
    def on_log(sample: zenoh.Sample) -> None:
        try:
            warnings.append(m.decode(sample.payload.to_bytes(), m.LogRecord))  # type: ignore[arg-type]
        except m.SchemaError:
            pass  # our own fuzz on log/fuzz

    hub_subs = [
        hub.declare_subscriber(keys.logs, on_log),
        hub.declare_subscriber(keys.topic("wheels"), lambda s: wheels.append(s.payload.to_bytes())),
        hub.declare_subscriber(keys.topic("decision"), lambda s: decisions.append(time.monotonic())),
    ]
    procs = {
        "logger": spawn("actors.logger", "--log-folder", str(tmp_path / "logs"), "--no-echo"),
        "body": spawn("actors.body", "--kind", "kinematic", "--maze", str(MAZE_1), "--realtime"),
        "controller": spawn("actors.controller"),
        "agent": spawn("actors.agent", "--config", str(ROOT / "config.conf"), "--out", str(tmp_path / "out"),
                       "--body", "kinematic"),
    }
    assert wait_for(lambda: set(procs) <= alive_tokens(hub, keys), timeout_s=30)
    assert wait_for(lambda: len(decisions) > 20, timeout_s=30), "the run did not start"
    before = {actor: _info(hub, keys, actor) for actor in procs}
    sent: dict[str, int] = {topic: 0 for topic in TARGETS}
    fuzzed_wheels: set[bytes] = set()
    started = time.monotonic()

    @settings(max_examples=400, deadline=None, derandomize=True, database=None,
              suppress_health_check=list(HealthCheck))
    @given(case=st.sampled_from(sorted(TARGETS)).flatmap(lambda t: st.tuples(st.just(t), bad_payloads(t))))
    def publish(case: tuple[str, bytes]) -> None:
        topic, payload = case
        hub.put(f"{keys.root}/{TARGETS[topic][0]}", payload, congestion_control=zenoh.CongestionControl.BLOCK)
        sent[topic] += 1
        if topic == "wheels":
            fuzzed_wheels.add(payload)

    publish()
    for topic, payload in KNOWN_BAD:  # values hypothesis may not pick: each must be refused too
        hub.put(f"{keys.root}/{TARGETS[topic][0]}", payload, congestion_control=zenoh.CongestionControl.BLOCK)
        sent[topic] += 1
        fuzzed_wheels.add(payload)
    fuzz_s = time.monotonic() - started

    def counted() -> bool:
        infos = {actor: _info(hub, keys, actor) for actor in procs}
        return all(_rejected(infos[a], f"{keys.root}/{suffix}") - _rejected(before[a], f"{keys.root}/{suffix}") >= sent[t]
                   for t, (suffix, _, subscribers) in TARGETS.items() for a in subscribers)

    wait_for(counted, timeout_s=10, period_s=0.2)
    decisions_at_end = len(decisions)
    assert wait_for(lambda: len(decisions) > decisions_at_end, timeout_s=5), "the run stopped"
    assert all(proc.poll() is None for proc in procs.values()), {a: p.poll() for a, p in procs.items()}
    after = {actor: _info(hub, keys, actor) for actor in procs}
    for sub in hub_subs:
        sub.undeclare()

    lines = []
    for topic, (suffix, _, subscribers) in TARGETS.items():
        key = f"{keys.root}/{suffix}"
        assert sent[topic] > 0, f"hypothesis sent nothing on {topic}"
        for actor in subscribers:
            rejected = _rejected(after[actor], key) - _rejected(before[actor], key)
            assert rejected == sent[topic], f"{actor} rejected {rejected} of the {sent[topic]} bad messages on {topic}"
            lines.append(f"{topic}->{actor}: sent {sent[topic]} rejected {rejected}")
    handled = {actor: after[actor]["accepted"] - before[actor]["accepted"] for actor in procs}
    assert handled["controller"] > 0 and handled["body"] > 0 and handled["logger"] > 0, handled

    # Each key's drops are logged at most once a second (the first at once, then one line with
    # the count of the interval's drops), not per message; every drop is in exactly one line.
    per_key: dict[tuple[str, str], int] = {}
    told: dict[tuple[str, str], int] = {}
    for rec in warnings:
        match = re.match(r"dropped (a message|\d+ messages) on ([^\s:]+)", rec.message)
        if match:
            count = 1 if match.group(1) == "a message" else int(match.group(1).split()[0])
            per_key[rec.component, match.group(2)] = per_key.get((rec.component, match.group(2)), 0) + 1
            told[rec.component, match.group(2)] = told.get((rec.component, match.group(2)), 0) + count
    allowed = 2 + math.ceil((time.monotonic() - started) / REJECT_LOG_INTERVAL_S)
    assert per_key and max(per_key.values()) <= allowed, {k: n for k, n in per_key.items() if n > allowed}
    for topic, (suffix, _, subscribers) in TARGETS.items():
        for actor in subscribers:
            key = f"{keys.root}/{suffix}"
            assert (actor, key) in per_key, f"{actor} never logged {topic}"
            rejected = _rejected(after[actor], key) - _rejected(before[actor], key)
            assert told[actor, key] <= rejected + _rejected(before[actor], key), (actor, key, told[actor, key])
    assert sum(per_key.values()) < sum(sent.values()) / 2

    # No wheel command but well-formed finite ones, none answering a refused frame.
    for payload in wheels:
        if payload in fuzzed_wheels:
            continue
        cmd = m.decode(payload, m.WheelCommand)
        assert math.isfinite(cmd.left_rad_s) and math.isfinite(cmd.right_rad_s) and cmd.seq < FUZZ_SEQ, cmd
    # No log record named a file outside the log folder, or any file but the actors'.
    assert {p.name for p in (tmp_path / "logs").iterdir()} <= {f"{a}.log" for a in procs}
    assert not list(tmp_path.glob("*.log")) and not list(tmp_path.parent.glob("evil*"))
    print(f"\nfuzz: {sum(sent.values())} bad messages in {fuzz_s:.1f} s; " + "; ".join(lines)
          + f"; handled meanwhile {handled}; warnings {sum(per_key.values())} in {len(per_key)} (actor, key)")


IMPOSSIBLE = {
    "front_m": st.floats(max_value=-1e-9) | st.floats(min_value=10.001),
    "left_m": st.floats(max_value=-1e-9),
    "right_m": st.just(math.nan),
    "yaw_deg": st.just(math.nan) | st.floats(min_value=360.001) | st.floats(max_value=-360.001),
    "t_s": st.just(math.inf) | st.floats(max_value=-1e-9),
}
"""Values no body can read (NaN and infinities included: in process, unlike on the wire, they exist)."""


@given(case=st.sampled_from(sorted(IMPOSSIBLE)).flatmap(lambda f: st.tuples(st.just(f), IMPOSSIBLE[f])))
@settings(max_examples=60, deadline=None, derandomize=True, database=None)
def test_an_impossible_frame_never_reaches_the_wheel_computation(case: tuple[str, float]) -> None:
    """A running controller answers an impossible frame with the wheels off and does not advance
    its algorithm; MAX_BAD_FRAMES of them in a row end the run as a sensor fault."""
    from actors.controller.base import MAX_BAD_FRAMES

    field, value = case
    ctl = Controller(config=m.ControllerConfig(), model=FREENOVE_4WD)
    good = m.Frame(seq=0, t_s=0.0, front_m=None, left_m=0.16, right_m=0.16, yaw_deg=90.0)
    for seq in range(30):  # a few cycles of a real start
        ctl.step(msgspec.structs.replace(good, seq=seq, t_s=seq * 0.05))
    cycles, performed = ctl.cycles, list(ctl.performed.com_actions)
    bad = msgspec.structs.replace(good, **({"seq": 30, "t_s": 1.5} | {field: value}))
    for k in range(MAX_BAD_FRAMES - 1):
        assert ctl.step(msgspec.structs.replace(bad, seq=30 + k)) == (0.0, 0.0)
    assert (ctl.cycles, ctl.performed.com_actions, ctl.finished) == (cycles, performed, False)
    ctl.step(msgspec.structs.replace(good, seq=100, t_s=1.5))  # one good frame resets the count
    for k in range(MAX_BAD_FRAMES):
        assert ctl.step(msgspec.structs.replace(bad, seq=200 + k)) == (0.0, 0.0)
    assert ctl.finished and ctl.result is not None
    assert ctl.result.failure.startswith(f"sensor fault: out of range {field}")
    assert math.isfinite(ctl.result.t_s)

"""A publisher takes only its topic's message types, on a real Zenoh session."""

from __future__ import annotations

import threading
import time

import pytest
import zenoh

from bridge import messages as m
from bridge.keys import Keys, Topic, Topics
from bridge.publisher import Publisher
from tests.conftest import wait_for

WHEELS = m.WheelCommand(seq=4, left_rad_s=1.0, right_rad_s=-1.0)
FRAME = m.Frame(seq=4, t_s=0.2, front_m=None, left_m=0.3, right_m=None, yaw_deg=90.0)


def _received(hub: zenoh.Session, key: str) -> tuple[list[tuple[str, bytes]], zenoh.Subscriber[None]]:
    got: list[tuple[str, bytes]] = []
    lock = threading.Lock()

    def on_sample(sample: zenoh.Sample) -> None:
        with lock:
            got.append((str(sample.encoding), sample.payload.to_bytes()))

    return got, hub.declare_subscriber(key, on_sample)


def _publisher(hub: zenoh.Session, keys: Keys, topic: Topic[m.M]) -> Publisher[m.M]:
    key = keys.topic(topic)
    return Publisher(pub=hub.declare_publisher(key), key=key, carries=topic.carries)


def test_a_message_of_another_type_is_refused_and_nothing_is_sent(hub: zenoh.Session, keys: Keys) -> None:
    key = keys.topic(Topics.WHEELS)
    got, sub = _received(hub, key)
    pub = _publisher(hub, keys, Topics.WHEELS)
    with pytest.raises(TypeError) as info:
        pub.put(FRAME)  # type: ignore[arg-type]  # the mistake under test
    assert str(info.value) == f"publisher on {key} takes WheelCommand, not Frame"
    pub.put(WHEELS)
    assert wait_for(lambda: len(got) == 1, timeout_s=5)
    time.sleep(0.1)
    assert got == [("application/json;WheelCommand", m.encode(WHEELS))]  # the Frame never went out
    sub.undeclare()


def test_a_union_topic_takes_each_member_and_names_them_all(hub: zenoh.Session, keys: Keys) -> None:
    key = keys.topic(Topics.CONTROL)
    got, sub = _received(hub, key)
    pub = _publisher(hub, keys, Topics.CONTROL)
    sent: list[m.AgentCommand] = [m.Start(config=m.ControllerConfig(), run_id="r1"),
                                  m.Configure(config=m.ControllerConfig(speed=6.0)), m.Abort(reason="enough")]
    for msg in sent:
        pub.put(msg)
    with pytest.raises(TypeError, match=rf"^publisher on {key} takes Start \| Configure \| Abort, not Frame$"):
        pub.put(FRAME)  # type: ignore[arg-type]  # the mistake under test
    assert wait_for(lambda: len(got) == 3, timeout_s=5)
    assert [Topics.CONTROL.decode(payload) for _, payload in got] == sent
    assert [encoding for encoding, _ in got] == [f"application/json;{type(msg).__name__}" for msg in sent]
    sub.undeclare()

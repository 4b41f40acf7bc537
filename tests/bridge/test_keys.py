"""Key expressions: one place, namespaced by robot, one message type per topic."""

from __future__ import annotations

import pytest

from bridge import messages as m
from bridge.keys import TOPICS, Keys, type_for_key


def test_every_key_is_under_the_robot_root() -> None:
    keys = Keys(robot="car7", namespace="lab")
    assert keys.root == "lab/car7"
    for topic in TOPICS:
        assert keys.topic(topic).startswith("lab/car7/")
    assert keys.log("body") == "lab/car7/log/body"
    assert keys.alive("agent") == "lab/car7/alive/agent"
    assert keys.heartbeat("body") == "lab/car7/heartbeat/body"


def test_two_robots_share_no_key() -> None:
    a, b = Keys(robot="a"), Keys(robot="b")
    keys_a = {a.topic(t) for t in TOPICS} | {a.log("body"), a.alive("body")}
    keys_b = {b.topic(t) for t in TOPICS} | {b.log("body"), b.alive("body")}
    assert not keys_a & keys_b


def test_type_for_key_names_the_carried_message() -> None:
    keys = Keys()
    assert type_for_key(keys.topic("frame")) is m.Frame
    assert type_for_key(keys.topic("wheels")) is m.WheelCommand
    assert type_for_key(keys.log("controller")) is m.LogRecord
    assert type_for_key("elsewhere/x/y") is None


@pytest.mark.parametrize("bad", ["a/b", "a*", "", "x y", "**"])
def test_names_that_are_not_one_chunk_are_refused(bad: str) -> None:
    with pytest.raises(ValueError, match="robot"):
        Keys(robot=bad)

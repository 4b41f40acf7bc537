"""Rejected samples: every one counted, at most one log line a key per interval, with the count."""

from __future__ import annotations

import logging
import re
import time

import pytest

from bridge.rejects import RejectCounter

KEY, OTHER = "mp/robot1/controller/wheels", "mp/robot1/body/frame"


@pytest.fixture
def lines(caplog: pytest.LogCaptureFixture) -> list[tuple[float, str]]:
    """(monotonic time, message) of every warning of the 'rejects' logger, as it is logged."""
    got: list[tuple[float, str]] = []

    class Keep(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            got.append((time.monotonic(), record.getMessage()))

    log = logging.getLogger("rejects")
    handler = Keep(level=logging.WARNING)
    log.addHandler(handler)
    yield got
    log.removeHandler(handler)


def test_a_flood_is_one_line_a_key_per_interval_with_what_was_dropped(lines: list[tuple[float, str]]) -> None:
    counter = RejectCounter(log=logging.getLogger("rejects"), interval_s=0.2)
    started = time.monotonic()
    sent = 0
    while time.monotonic() - started < 0.9:
        counter.reject(KEY, f"malformed JSON: byte {sent}")
        if sent % 3 == 0:
            counter.reject(KEY, "out of range left_rad_s: 1e6")
            sent += 1
        sent += 1
        time.sleep(0.001)
    time.sleep(0.3)  # the line about the last interval's drops comes at its end, without another drop
    assert counter.rejected == sent and counter.snapshot()["by_key"][KEY] == [0, sent]
    assert lines[0][1].startswith(f"dropped a message on {KEY}: malformed JSON: byte 0")
    counted = 1
    for _, text in lines[1:]:
        match = re.fullmatch(rf"dropped (\d+) messages on {KEY} in (\d+\.\d) s \((.*)\); the last: (.*)", text)
        assert match, text
        counted += int(match.group(1))
        kinds = dict((kind, int(n)) for n, kind in (part.split(" ", 1) for part in match.group(3).split(", ")))
        assert set(kinds) <= {"malformed JSON", "out of range left_rad_s"} and sum(kinds.values()) == int(match.group(1))
    assert counted == sent, "every drop is in exactly one line"
    times = [t for t, _ in lines]
    assert all(b - a >= 0.2 * 0.9 for a, b in zip(times, times[1:])), times
    assert 4 <= len(lines) <= 1 + 1.2 / 0.2, lines


def test_keys_are_limited_apart_and_a_lone_drop_is_logged_at_once(lines: list[tuple[float, str]]) -> None:
    counter = RejectCounter(log=logging.getLogger("rejects"), interval_s=0.2)
    counter.reject(KEY, "malformed JSON: x")
    counter.reject(OTHER, "invalid message: y")
    assert [text for _, text in lines] == [f"dropped a message on {KEY}: malformed JSON: x",
                                           f"dropped a message on {OTHER}: invalid message: y"]
    counter.reject(KEY, "malformed JSON: z")  # within the interval: held, then told alone
    assert len(lines) == 2
    time.sleep(0.3)
    assert lines[2][1] == f"dropped a message on {KEY}: malformed JSON: z"
    time.sleep(0.25)
    counter.reject(KEY, "handler failed: boom")  # a quiet interval later: at once again
    assert lines[3][1] == f"dropped a message on {KEY}: handler failed: boom"
    counter.accept(KEY)
    assert counter.snapshot() == {"accepted": 1, "rejected": 4, "by_key": {KEY: [1, 3], OTHER: [0, 1]}}


def test_flush_tells_what_is_held_now(lines: list[tuple[float, str]]) -> None:
    counter = RejectCounter(log=logging.getLogger("rejects"), interval_s=60.0)
    for k in range(5):
        counter.reject(KEY, f"malformed JSON: {k}")
    counter.flush()
    assert [text for _, text in lines][1:] == [
        f"dropped 4 messages on {KEY} in 0.0 s (4 malformed JSON); the last: malformed JSON: 4"]
    counter.flush()
    assert len(lines) == 2

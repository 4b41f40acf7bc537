"""ZenohLogHandler on a real Zenoh session: what it publishes, when, and in which order."""

from __future__ import annotations

import logging
import threading
import time

import zenoh

from bridge import messages as m
from bridge.log_handler import ZenohLogHandler
from bridge.keys import Keys
from tests.conftest import wait_for


def _listen(hub: zenoh.Session, keys: Keys) -> tuple[list[str], zenoh.Subscriber[None]]:
    got: list[str] = []
    lock = threading.Lock()

    def on_sample(sample: zenoh.Sample) -> None:
        with lock:
            got.append(m.decode_as(sample.payload.to_bytes(), (m.LogRecord,)).message)

    return got, hub.declare_subscriber(keys.log("toy"), on_sample)


def _emit(handler: ZenohLogHandler, text: str) -> None:
    handler.handle(logging.LogRecord("controller", logging.INFO, __file__, 1, text, None, None))


def test_records_logged_during_a_hold_go_out_in_order_when_it_ends(hub: zenoh.Session, keys: Keys) -> None:
    got, sub = _listen(hub, keys)
    handler = ZenohLogHandler(session=hub, keys=keys, component="toy")
    handler.logger_ready()
    _emit(handler, "before")
    assert wait_for(lambda: got == ["before"], timeout_s=5)
    with handler:
        _emit(handler, "one")
        with handler:  # holds nest: the outer one decides
            _emit(handler, "two")
        _emit(handler, "three")
        time.sleep(0.2)
        assert got == ["before"]
    assert wait_for(lambda: got == ["before", "one", "two", "three"], timeout_s=5), got
    _emit(handler, "after")
    assert wait_for(lambda: got[-1] == "after", timeout_s=5), got
    handler.close()
    sub.undeclare()


def test_closing_during_a_hold_publishes_what_it_held(hub: zenoh.Session, keys: Keys) -> None:
    """An actor stopped while it answers a frame loses none of the records of that frame."""
    got, sub = _listen(hub, keys)
    handler = ZenohLogHandler(session=hub, keys=keys, component="toy")
    handler.logger_ready()
    handler.__enter__()
    _emit(handler, "held at shutdown")
    handler.close()
    handler.__exit__(None, None, None)  # the hold ends after the close: nothing more, no error
    assert wait_for(lambda: got == ["held at shutdown"], timeout_s=5), got
    sub.undeclare()

"""The logger actor writes N of N records, in the report's format, one file per component."""

from __future__ import annotations

import re
import signal

import pytest
import zenoh

from bridge.keys import Keys
from tests.conftest import alive_tokens, wait_for

TOY = "tests.bridge.toy_actors"
LINE = re.compile(r"^\[\d\d:\d\d:\d\d\] \[(\w+)\]\[(TRACE|DEBUG|INFO|WARNING)\] -> record (\d+) at \2$")
KEPT = {"none": set(), "low": {"INFO", "WARNING"}, "mid": {"DEBUG", "INFO", "WARNING"},
        "high": {"TRACE", "DEBUG", "INFO", "WARNING"}}


@pytest.mark.parametrize("severity", ["none", "low", "mid", "high"])
def test_logger_writes_every_record_the_severity_keeps(spawn, hub, keys: Keys, tmp_path, severity: str) -> None:
    n = 250
    logger = spawn("actors.logger", "--log-folder", str(tmp_path), "--severity", severity, "--no-echo")
    assert wait_for(lambda: "logger" in alive_tokens(hub, keys))
    chatters = [spawn(TOY, "chatter", "--name", name, "--count", str(n), "--severity", "high") for name in ("body", "controller")]
    for proc in chatters:
        assert wait_for(lambda: proc.stdout.readline().startswith("chatter: done"), timeout_s=20)  # type: ignore[union-attr]
    for proc in chatters:
        proc.send_signal(signal.SIGTERM)
        proc.wait(5)
    logger.send_signal(signal.SIGTERM)
    logger.wait(5)
    assert logger.returncode == 0
    for component in ("body", "controller"):
        path = tmp_path / f"{component}.log"
        lines = path.read_text().splitlines() if path.exists() else []
        lines = [line for line in lines if "record" in line]
        assert all(LINE.match(line) for line in lines), lines[:3]
        levels = [LINE.match(line).group(2) for line in lines]  # type: ignore[union-attr]
        assert set(levels) == KEPT[severity]
        assert len(lines) == n * len(KEPT[severity])
        if lines:
            assert LINE.match(lines[0]).group(1) == component.capitalize()  # type: ignore[union-attr]


def test_the_logger_listens_before_it_is_seen_alive(spawn, hub, keys: Keys, tmp_path) -> None:
    """Every actor publishes the records it held the moment it sees the logger's token: by then
    the logger's subscription must already reach it (else those records are lost)."""
    record_pub = hub.declare_publisher(keys.log("body"))
    matching_when_alive: list[bool] = []

    def on_token(sample: zenoh.Sample) -> None:
        if sample.kind == zenoh.SampleKind.PUT and str(sample.key_expr) == keys.alive("logger"):
            matching_when_alive.append(record_pub.matching_status.matching)

    # on Zenoh's own thread, while it takes the token in: a callback thread would look later
    tokens = hub.liveliness().declare_subscriber(keys.alive_all, zenoh.handlers.Callback(on_token, indirect=False))
    spawn("actors.logger", "--log-folder", str(tmp_path), "--no-echo")
    assert wait_for(lambda: matching_when_alive, timeout_s=20)
    tokens.undeclare()
    record_pub.undeclare()
    assert matching_when_alive == [True]


def test_a_record_goes_to_the_file_of_its_key_and_a_huge_one_is_cut(spawn, hub, keys: Keys, tmp_path) -> None:
    """The key names the file (only its actor may put there); a record claiming another
    component is refused; a message beyond MAX_MESSAGE_CHARS is cut, and says so."""
    import time

    from actors.logger.actor import MAX_MESSAGE_CHARS
    from bridge import messages as m

    logger = spawn("actors.logger", "--log-folder", str(tmp_path), "--no-echo")
    assert wait_for(lambda: "logger" in alive_tokens(hub, keys))

    def record(component: str, message: str, seq: int) -> bytes:
        return m.encode(m.LogRecord(component=component, level=40, levelname="ERROR", time_s=time.time(),
                                    message=message, seq=seq))

    block = zenoh.CongestionControl.BLOCK  # as an actor's log publisher puts: never dropped
    hub.put(keys.log("controller"), record("agent", "claims to be the agent", 1), congestion_control=block)
    hub.put(keys.log("controller"), record("controller", "y" * (3 * MAX_MESSAGE_CHARS), 2), congestion_control=block)
    hub.put(keys.log("controller"), record("controller", "the last one", 3), congestion_control=block)
    # The logger is an observer (nice +10): on a busy machine it writes late, never not at all.
    assert wait_for(lambda: "the last one" in ((tmp_path / "controller.log").read_text()
                                              if (tmp_path / "controller.log").exists() else ""), timeout_s=30)
    logger.send_signal(signal.SIGTERM)
    logger.wait(5)
    assert not (tmp_path / "agent.log").exists()
    text = (tmp_path / "controller.log").read_text()
    assert "claims to be the agent" not in text
    assert f"[... {2 * MAX_MESSAGE_CHARS} characters cut]" in text
    assert max(len(line) for line in text.splitlines()) < MAX_MESSAGE_CHARS + 200

"""mp-interface: every message's schema from bridge.messages, by message or topic name."""

from __future__ import annotations

import msgspec
import pytest

from bridge import messages as m
from bridge.interface import main


def test_list_names_every_message_and_its_topics(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["list"]) == 0
    rows = {line.split()[0]: line.split(None, 1)[1] for line in capsys.readouterr().out.splitlines()}
    assert list(rows) == [cls.__name__ for cls in m.ALL_MESSAGES]
    assert rows["Frame"] == "frame" and rows["Abort"] == "control, stop" and rows["LogRecord"] == "log/<actor>"


@pytest.mark.parametrize("cls", m.ALL_MESSAGES, ids=lambda cls: cls.__name__)
def test_show_prints_every_field_with_its_type(cls: type[m.Message], capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["show", cls.__name__]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith(f"# {cls.__name__}: ") and lines[1] == f'type: "{cls.__name__}"'
    top = [line.split(":")[0] for line in lines[2:] if not line.startswith(" ")]
    assert top == [info.name for info in msgspec.structs.fields(cls)]


def test_show_gives_defaults_docs_and_nested_messages(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["show", "Frame"]) == 0
    frame = capsys.readouterr().out.splitlines()
    assert "front_m: float | None" in frame and "gate: bool = false" in frame
    assert "v: int = 1  # schema version" in frame
    assert main(["show", "control"]) == 0
    control = capsys.readouterr().out
    assert [line for line in control.splitlines() if line.startswith("# ") and ":" in line] == [
        "# Start: Begin exploring with this configuration.", "# Configure: Hot reload: apply this configuration "
        "from the next cycle on.", "# Abort: End the run now, as a failure with this reason (motors stop)."]
    assert "    speed: float = 8.0" in control and "    # ControllerConfig" in control
    assert "time_budget_s: float = 3600.0  # Robot-time budget" in control


def test_an_unknown_name_is_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["show", "Fram"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("mp-interface: no message or topic 'Fram' (messages: Frame, ")

"""The severity gate and what of other libraries' logging reaches the log files."""

from __future__ import annotations

import logging

import pytest

from bridge.logs import TRACE, OwnRecordsOnly, passes, threshold


def _record(name: str, level: int) -> logging.LogRecord:
    return logging.LogRecord(name, level, __file__, 1, "message", None, None)


@pytest.mark.parametrize(("severity", "level", "kept"), [
    ("none", logging.CRITICAL, False), ("low", logging.INFO, True), ("low", logging.DEBUG, False),
    ("mid", logging.DEBUG, True), ("mid", TRACE, False), ("high", TRACE, True),
])
def test_the_severities_keep_the_levels_of_the_report(severity: str, level: int, kept: bool) -> None:
    assert passes(severity, level) is kept


def test_an_unknown_severity_is_a_one_line_error_naming_it() -> None:
    with pytest.raises(ValueError, match="'loud' is not one of none, low, mid, high"):
        threshold("loud")


@pytest.mark.parametrize(("name", "level", "kept"), [
    ("controller", TRACE, True), ("body.freenove", logging.DEBUG, True), ("agent", logging.DEBUG, True),
    ("zenoh-session", logging.INFO, True),
    ("matplotlib.font_manager", logging.DEBUG, False), ("watchfiles.main", logging.INFO, False),
    ("matplotlib", logging.WARNING, True), ("PIL.PngImagePlugin", logging.ERROR, True),
    ("controllers", logging.DEBUG, False),
])
def test_other_libraries_reach_the_logs_from_warning_only(name: str, level: int, kept: bool) -> None:
    assert OwnRecordsOnly().filter(_record(name, level)) is kept

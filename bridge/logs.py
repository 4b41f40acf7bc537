"""Log levels and the report's severity gate (SPEC §9).

Actors log through the standard ``logging`` module. The report's severities map onto levels:
``low`` keeps the key events (INFO and above), ``mid`` adds DEBUG, ``high`` adds TRACE (every
cycle's detail). ``none`` keeps nothing.
"""

from __future__ import annotations

import logging

TRACE = 5
logging.addLevelName(TRACE, "TRACE")

SEVERITIES = ("none", "low", "mid", "high")
_THRESHOLD = {"none": logging.CRITICAL + 10, "low": logging.INFO, "mid": logging.DEBUG, "high": TRACE}


def threshold(severity: str) -> int:
    """The lowest logging level a severity lets through."""
    try:
        return _THRESHOLD[severity]
    except KeyError:
        raise ValueError(f"severity {severity!r} is not one of {', '.join(SEVERITIES)}") from None


def passes(severity: str, level: int) -> bool:
    """Whether a record at level is kept under severity."""
    return level >= threshold(severity)


OWN_LOGGERS = frozenset({"agent", "body", "controller", "logger", "launch", "foxglove", "zenoh-session"})
"""Top-level names of MetalPhoenix's loggers: they follow the severity; every other library's
records (matplotlib's font search, watchfiles' polling...) are kept from WARNING only."""


class OwnRecordsOnly(logging.Filter):
    """Lets a third-party library's record through only at WARNING or above."""

    def filter(self, record: logging.LogRecord) -> bool:
        return record.levelno >= logging.WARNING or record.name.split(".", 1)[0] in OWN_LOGGERS

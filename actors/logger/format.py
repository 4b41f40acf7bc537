"""The report's log line format: ``[HH:MM:SS] [Controller][INFO] -> message``, with the component's
robot time beside the wall clock once it has one: ``[HH:MM:SS] [t 12.350 s] [Controller][INFO] -> ...``
(at 50x real time, one wall second is 50 s of the robot's)."""

from __future__ import annotations

import logging
import time

from bridge.messages import LogRecord

_COLOURS = {
    "TRACE": "\033[90m",
    "DEBUG": "\033[36m",
    "INFO": "\033[32m",
    "WARNING": "\033[33m",
    "ERROR": "\033[31m",
    "CRITICAL": "\033[1;31m",
}
_RESET = "\033[0m"


def format_line(rec: LogRecord) -> str:
    """One line of a component's log file (multi-line messages are indented, not split)."""
    clock = time.strftime("%H:%M:%S", time.localtime(rec.time_s))
    text = rec.message.replace("\n", "\n    ")
    robot = "" if rec.robot_time_s is None else f" [t {rec.robot_time_s:.3f} s]"
    return f"[{clock}]{robot} [{rec.component.capitalize()}][{rec.levelname}] -> {text}"


def colour_line(rec: LogRecord) -> str:
    """The same line coloured by level, for a terminal."""
    colour = _COLOURS.get(rec.levelname, "")
    return f"{colour}{format_line(rec)}{_RESET}" if colour else format_line(rec)


def level_name(level: int) -> str:
    """The standard name of a logging level."""
    return logging.getLevelName(level)

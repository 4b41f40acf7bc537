"""The controller's own enumerations (the tree's nodes and slots), decisions and failure.

The vocabulary it shares with the rest of the robot (Compass, Command, Mode, State, Position)
is world.enums; logs and messages use the member names, never enum reprs.
"""

from __future__ import annotations

from enum import Enum

from world.enums import Command, Compass


class NodeType(Enum):
    """A tree node's type; its initial is the third letter of an edge label."""

    OBSERVED = "O"
    EXPLORED = "E"
    DEAD_END = "D"
    FINAL = "F"


class Slot(Enum):
    """A child slot, relative to the robot's heading when the child was observed."""

    LEFT = "L"
    MID = "M"
    RIGHT = "R"


Pair = tuple[Command, Compass | None]
"""A decision [Command, Compass]; the compass is None for START, STOP and BALANCE."""


def pair_names(pair: Pair) -> tuple[str, str | None]:
    """A decision by names, as it goes on the wire and into the results."""
    command, action = pair
    return command.name, None if action is None else action.name


class ControllerFailure(Exception):
    """A clean end of the run as a failure; the message is the one-line reason."""

"""The report's enumerations (SPEC §4), the compass arithmetic and the failure exception.

Values are the report's; logs and messages use the member names, never enum reprs. Every other
controller module imports from here, so the shared ``ControllerFailure`` lives here too.
"""

from __future__ import annotations

from enum import Enum


class State(Enum):
    """What the robot is doing."""

    STARTING = -1
    STOPPED = 0
    RUNNING = 1
    ROTATING = 2
    SENSING = 3
    BALANCING = 4


class Position(Enum):
    """Where the robot is, topologically (not its coordinates)."""

    UNKNOWN = 0
    INITIAL = 1
    CORRIDOR = 2
    JUNCTION = 3


class Mode(Enum):
    """Exploring new ground or escaping a dead end."""

    EXPLORING = 0
    ESCAPING = 1


class Command(Enum):
    """The command half of a decision [Command, Compass]."""

    START = -1
    STOP = 0
    RUN = 1
    ROTATE = 2
    GO_TO_JUNCTION = 3
    BALANCE = 4


class Compass(Enum):
    """A compass heading in degrees (EAST 0, NORTH 90, counter-clockwise positive)."""

    NORTH = 90.0
    SOUTH = -90.0
    EAST = 0.0
    WEST = 180.0

    @property
    def letter(self) -> str:
        """N, S, E or W (the tree labels)."""
        return self.name[0]

    @property
    def left(self) -> Compass:
        """The heading 90 degrees counter-clockwise."""
        return _LEFT[self]

    @property
    def right(self) -> Compass:
        """The heading 90 degrees clockwise."""
        return _RIGHT[self]

    @property
    def opposite(self) -> Compass:
        """The heading behind."""
        return _LEFT[_LEFT[self]]

    @classmethod
    def nearest(cls, yaw_deg: float) -> Compass:
        """The compass point within 45 degrees of yaw_deg."""
        return min(cls, key=lambda c: abs(angle_diff_deg(c.value, yaw_deg)))

    @classmethod
    def parse(cls, text: str) -> Compass:
        """A compass point from its name or initial (case-insensitive)."""
        key = text.strip().upper()
        for c in cls:
            if key in (c.name, c.letter):
                return c
        raise ValueError(f"compass point {text!r} is not one of NORTH, SOUTH, EAST, WEST")


_LEFT = {Compass.NORTH: Compass.WEST, Compass.WEST: Compass.SOUTH,
         Compass.SOUTH: Compass.EAST, Compass.EAST: Compass.NORTH}
_RIGHT = {v: k for k, v in _LEFT.items()}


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


def angle_diff_deg(target_deg: float, current_deg: float) -> float:
    """Signed shortest rotation from current to target, in (-180, 180] degrees."""
    d = (target_deg - current_deg) % 360.0
    return d - 360.0 if d > 180.0 else d


def pair_names(pair: Pair) -> tuple[str, str | None]:
    """A decision by names, as it goes on the wire and into the results."""
    command, action = pair
    return command.name, None if action is None else action.name


class ControllerFailure(Exception):
    """A clean end of the run as a failure; the message is the one-line reason."""

"""The robot's shared vocabulary: compass points and their arithmetic, and the report's mode,
state, position and command (SPEC §4).

Maze files, bodies, the controller, the agent and the wire messages (bridge.messages) all use
these: a compass point is a ``Compass`` everywhere (its name, its initial or its heading in
degrees), and a decision's mode, state and position go on the wire as the names of their
members (StrEnum values), as they did when they were plain strings.
"""

from __future__ import annotations

import math
from enum import Enum, StrEnum


class State(StrEnum):
    """What the robot is doing."""

    STARTING = "STARTING"
    STOPPED = "STOPPED"
    RUNNING = "RUNNING"
    ROTATING = "ROTATING"
    SENSING = "SENSING"
    BALANCING = "BALANCING"


class Position(StrEnum):
    """Where the robot is, topologically (not its coordinates)."""

    UNKNOWN = "UNKNOWN"
    INITIAL = "INITIAL"
    CORRIDOR = "CORRIDOR"
    JUNCTION = "JUNCTION"


class Mode(StrEnum):
    """Exploring new ground or escaping a dead end (the tree search); a cell-map strategy also
    returns to the start and speed-runs the known path (floodfill)."""

    EXPLORING = "EXPLORING"
    ESCAPING = "ESCAPING"
    RETURNING = "RETURNING"
    SPEED_RUN = "SPEED_RUN"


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
        """N, S, E or W (the tree labels, the sides of a maze file's cells)."""
        return self.name[0]

    @property
    def step(self) -> tuple[int, int]:
        """The (column, row) offset of the next cell this way (rows count from the south)."""
        return _STEP[self]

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
        """The compass point within 45 degrees of yaw_deg (of two as near, the first declared)."""
        return min(_BY_VALUE, key=lambda pair: abs(angle_diff_deg(pair[0], yaw_deg)))[1]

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
_STEP = {Compass.NORTH: (0, 1), Compass.EAST: (1, 0), Compass.SOUTH: (0, -1), Compass.WEST: (-1, 0)}
CLOCKWISE = (Compass.NORTH, Compass.EAST, Compass.SOUTH, Compass.WEST)
"""The four points clockwise from north: the order of a maze file's cell sides."""
_BY_VALUE = tuple((float(c.value), c) for c in Compass)
"""(degrees, point) in the order of declaration (iterating an Enum class is slow)."""


def angle_diff_deg(target_deg: float, current_deg: float) -> float:
    """Signed shortest rotation from current to target, in (-180, 180] degrees."""
    d = (target_deg - current_deg) % 360.0
    return d - 360.0 if d > 180.0 else d


def wrap_deg(deg: float) -> float:
    """Degrees in (-180, 180]."""
    deg = math.remainder(deg, 360.0)
    return 180.0 if deg == -180.0 else deg

"""The report's maze dimensions and what follows from them: cell pitch and junction distance.

The one definition of the corridor and wall defaults and ranges: the config loader, the actors'
command lines, the world's geometry and the controller's default configuration all read them
here. Nothing imported, so that the wire schema (bridge.messages) takes its defaults from it,
and the controller its cells and the largest maze side without loading numpy with the maze files.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, TypeAlias

if TYPE_CHECKING:
    import argparse

Cell: TypeAlias = tuple[int, int]
"""(column, row); column 0 = west, row 0 = south (the bottom line of a maze file)."""
MAX_SIDE = 64
"""The most cells a maze may have along a side."""

CORRIDOR_M = 0.47
"""Free corridor width between two walls (the report's maze)."""
WALL_M = 0.10
"""Wall thickness (the report's maze)."""
CORRIDOR_RANGE_M = (0.45, 0.50)
"""The corridor widths the report's robot is built for."""
MIN_WALL_M = 0.10
"""The thinnest wall the report allows."""


def cell_pitch_m(*, corridor_m: float, wall_m: float) -> float:
    """The distance between the centres of two neighbouring cells: a corridor and a wall."""
    return corridor_m + wall_m


def junction_distance_m(*, corridor_m: float) -> float:
    """How far past a side opening the junction centre lies: half the corridor width."""
    return corridor_m / 2.0


CELL_PITCH_M = cell_pitch_m(corridor_m=CORRIDOR_M, wall_m=WALL_M)
"""The pitch of the report's maze."""
JUNCTION_DISTANCE_M = junction_distance_m(corridor_m=CORRIDOR_M)
"""The junction distance of the report's maze."""


def add_dimension_args(parser: argparse.ArgumentParser) -> None:
    """--corridor-m and --wall-m, for an actor that builds the world of a maze alone."""
    lo, hi = CORRIDOR_RANGE_M
    parser.add_argument("--corridor-m", type=float, default=CORRIDOR_M, metavar="M",
                        help=f"free corridor width, {lo:.2f}-{hi:.2f} m (default %(default)s)")
    parser.add_argument("--wall-m", type=float, default=WALL_M, metavar="M",
                        help=f"wall thickness, at least {MIN_WALL_M:.2f} m (default %(default)s)")

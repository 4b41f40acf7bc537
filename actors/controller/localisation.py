"""Where the robot is on the cell grid, by dead reckoning, and the loop check of the tree strategy.

``DeadReckoning`` integrates the wheel speeds the controller itself commanded over robot time,
along the heading the yaw sensor reads — never the simulator's ground truth — and is snapped to
the nearest cell centre at every stop, so that its error never accumulates past one leg.
Coordinates are metres with the centre of cell (c, r) at (c * pitch, r * pitch).

``LoopDetector`` gives the report's tree search (which assumes a perfect maze) a way to notice a
loop: on a perfect maze a new branch only ever leads into cells never visited, so re-entering a
visited cell while EXPLORING means the maze has a loop, and the run ends cleanly instead of
circling.
"""

from __future__ import annotations

import math

from world.robot_model import FREENOVE_4WD, RobotModel, Wheels
from actors.controller.cellmap import STEP
from world.enums import Compass, angle_diff_deg
from world.dimensions import Cell

LOOP_FAILURE = "maze has loops; use tremaux or floodfill"
"""The failure reason of a tree run that explored into a cell it had already visited."""


class DeadReckoning:
    """The robot's position from its heading and its travelled distance, snapped at stops."""

    def __init__(self, *, cell: Cell, pitch_m: float, model: RobotModel = FREENOVE_4WD) -> None:
        if not pitch_m > 0.0:
            raise ValueError(f"cell_pitch_m={pitch_m} must be > 0")
        self.pitch_m = pitch_m
        self.model = model
        self.x_m, self.y_m = cell[0] * pitch_m, cell[1] * pitch_m
        self.distance_m = 0.0
        """Odometry: the distance travelled, forward or back."""
        self._wheels: Wheels = (0.0, 0.0)
        self._t_s: float | None = None
        self._yaw_deg = 0.0

    def advance(self, t_s: float, yaw_deg: float) -> None:
        """Move by the wheels last commanded, over the robot time since the previous frame: the
        chord of the arc from the previous yaw to this one, as a body integrates it."""
        if self._t_s is not None:
            v_m_s, _ = self.model.body_twist(*self._wheels)
            arc_m = v_m_s * (t_s - self._t_s)
            half = math.radians(angle_diff_deg(yaw_deg, self._yaw_deg)) / 2.0
            chord_m = arc_m * (math.sin(half) / half if half else 1.0)
            mid = math.radians(self._yaw_deg) + half
            self.x_m += chord_m * math.cos(mid)
            self.y_m += chord_m * math.sin(mid)
            self.distance_m += abs(arc_m)
        self._t_s, self._yaw_deg = t_s, yaw_deg

    def command(self, wheels: Wheels) -> None:
        """The wheel speeds sent in answer to the frame just advanced to."""
        self._wheels = wheels

    @property
    def cell(self) -> Cell:
        """The cell whose centre is nearest."""
        return (math.floor(self.x_m / self.pitch_m + 0.5), math.floor(self.y_m / self.pitch_m + 0.5))

    def along_m(self, cell: Cell, heading: Compass) -> float:
        """How far past the centre of cell the robot is, along heading (negative: before it)."""
        dc, dr = STEP[heading]
        return (self.x_m - cell[0] * self.pitch_m) * dc + (self.y_m - cell[1] * self.pitch_m) * dr

    def set_along(self, cell: Cell, heading: Compass, along_m: float) -> None:
        """Correct the position along heading (e.g. from a wall measured ahead); the other
        coordinate is kept."""
        dc, dr = STEP[heading]
        shift = along_m - self.along_m(cell, heading)
        self.x_m += shift * dc
        self.y_m += shift * dr

    def snap(self) -> Cell:
        """At a stop: put the estimate on the nearest cell centre and return that cell."""
        cell = self.cell
        self.x_m, self.y_m = cell[0] * self.pitch_m, cell[1] * self.pitch_m
        return cell


class LoopDetector:
    """Tells the tree strategy that it explored into a cell it had already visited.

    Call ``advance`` with every frame and ``command`` with every answer (the odometry), and
    ``sensing`` at every SENSING stop; the cell coordinates are relative to the start.
    """

    def __init__(self, *, pitch_m: float, model: RobotModel = FREENOVE_4WD) -> None:
        self.odometry = DeadReckoning(cell=(0, 0), pitch_m=pitch_m, model=model)
        self.visited: set[Cell] = {(0, 0)}
        self._cell: Cell = (0, 0)
        self._reentered: list[Cell] = []
        """Cells entered again since the last SENSING stop."""

    def advance(self, t_s: float, yaw_deg: float) -> None:
        self.odometry.advance(t_s, yaw_deg)
        cell = self.odometry.cell
        if cell != self._cell:
            if cell in self.visited:
                self._reentered.append(cell)
            self.visited.add(cell)
            self._cell = cell

    def command(self, wheels: Wheels) -> None:
        self.odometry.command(wheels)

    def sensing(self, *, exploring: bool) -> Cell | None:
        """At a SENSING stop (snapped to the grid): the first visited cell entered again on the way
        here if the robot came EXPLORING a new branch — the maze has a loop — else None."""
        self._cell = self.odometry.snap()
        self.visited.add(self._cell)
        reentered, self._reentered = self._reentered, []
        return reentered[0] if exploring and reentered else None

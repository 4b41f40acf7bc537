"""The cell-map controller: Trémaux or flood fill on mazes with loops, same interface as Controller.

The robot drives from cell centre to cell centre on the report's motion primitives (RUN ticks
at speed holding the heading and the corridor centre line, STOP, ROTATE, BALANCE). Its cell
comes from dead reckoning (``localisation``), corrected by the wall measured ahead and snapped
to the grid at every stop. A cell's three visible sides are sensed into the ``CellMap`` just
before its centre (the side sensors sit at the chassis centre, so they see that cell's side
walls); the strategy then picks the side to leave by. Straight on, the robot does not stop;
otherwise it stops at the centre and turns. The run ends at the exit gate once the strategy
says the gate counts (flood fill: on its speed run). Decisions, the tree (``visit_tree``: the
report's format) and the result are the same messages as the tree strategy's; the map goes out
as a CellMapSnapshot whenever it changed and ends in the result's ``cell_map``.

Frames go through the tick pipeline of ``ControllerBase``, as the tree Controller's do: an
impossible frame is refused by the gate without reaching the odometry or the algorithm, and
MAX_BAD_FRAMES of them in a row, or a stuck sensor (actors.controller.guard), end the run with
the reason.
"""

from __future__ import annotations

import logging
from collections.abc import Generator
from typing import Any

from world.robot_model import FREENOVE_4WD, RobotModel, Wheels
from bridge.messages import CellMapSnapshot, ControllerConfig, Frame
from actors.controller.cellmap import CellMap, Side, neighbour
from actors.controller.core import check_config
from actors.controller.enums import ControllerFailure, Pair
from world.enums import Command, Compass, Mode, Position, State
from actors.controller.localisation import DeadReckoning
from actors.controller.motion import STOP
from actors.controller.base import ControllerBase, snapshot_due
from actors.controller.strategies.registry import CellDecider, make_strategy, strategy_class
from actors.controller.strategies.visit_tree import VisitTree
from world.dimensions import Cell

log = logging.getLogger("controller")

SENSE_LEAD_M = 0.08
"""A cell's sides are sensed this far before its centre: far enough to stop at the centre if the
strategy turns there, well clear of the posts at the cell's corners."""
FRONT_FIX_M = 0.08
"""A wall measured ahead within this of where the grid puts a wall corrects the position."""
FRONT_GUARD_M = 0.03
"""A wall this much closer than a cell centre's reading stops the robot whatever it thought."""
RUN_FIXED = ("strategy", "start_cell", "goal_cells", "cell_pitch_m")
"""Configuration fields a hot reload cannot change during a run."""


class CellController(ControllerBase):
    """Trémaux or flood fill on the cell map, fed one frame per tick (the Controller interface)."""

    def __init__(self, *, config: ControllerConfig, model: RobotModel = FREENOVE_4WD) -> None:
        self.priority, _ = check_config(config)
        self.start: Cell = (int(config.start_cell[0]), int(config.start_cell[1]))
        self.odometry = DeadReckoning(cell=self.start, pitch_m=config.cell_pitch_m, model=model)
        super().__init__(model=model, config=config, reckoning=self.odometry)
        self.strategy: CellDecider = make_strategy(config, self.priority)
        self.cell_map = CellMap()
        self.visits = VisitTree(start=self.start, cmap=self.cell_map)
        self.tree = self.visits.tree
        self._published_map = -1
        self._gate_ignored = False

    # --- the interface the actor calls -------------------------------------------------

    def configure(self, config: ControllerConfig) -> None:
        """Hot reload from the next cell on; the strategy, start, goal and pitch stay the run's."""
        check_config(config)
        changed = [name for name in RUN_FIXED if getattr(config, name) != getattr(self.config, name)]
        if changed:
            raise ValueError(f"{', '.join(changed)} cannot change during a run (they apply to the next one)")
        self._pending = config

    def _on_frame(self, frame: Frame) -> Wheels | None:
        """The exit gate ends the run once the strategy says it counts (else it is logged once)."""
        if not frame.gate:
            return None
        if self.strategy.final:
            return self._goal(frame)
        if not self._gate_ignored:
            self._gate_ignored = True
            log.info("gate passed on the %s run: the run goes on", self.strategy.mode)
        return None

    # --- the algorithm -----------------------------------------------------------------

    def algorithm(self) -> Generator[Wheels, Frame, None]:
        """Sense the start cell, then forever: decide, turn if needed, drive to the next stop."""
        motion = self.motion
        heading = Compass.nearest(motion.frame.yaw_deg)
        cell = self.odometry.snap()
        knows_goal = strategy_class(self.config.strategy).knows_goal
        goal = sorted(tuple(c) for c in self.config.goal_cells) if knows_goal else None
        log.info("cell controller started: strategy %s, start %s facing %s, goal %s, speed %g, priority %s",
                 self.config.strategy, cell, heading.name, goal or "the exit gate (unknown)",
                 self.config.speed, ", ".join(c.name for c in self.priority))
        self.performed.record((Command.START, None))
        self._sense(cell, heading, along_m=0.0)
        # SPEC §2: the robot starts with its back against a wall
        if self.cell_map.get(cell, heading.opposite) is Side.UNKNOWN:
            self.cell_map.set(cell, heading.opposite, Side.WALL)
        yield from self._balance_if_needed()
        side = self._decide(cell, None, heading)
        while True:
            if side is not heading:
                yield from self._rotate(side)
                heading = side
            cell, side = yield from self._drive(cell, heading)

    def _drive(self, cell: Cell, heading: Compass) -> Generator[Wheels, Frame, tuple[Cell, Compass]]:
        """Drive on from cell: sense each next cell just before its centre and go straight through
        while the strategy says so; stop at the centre of the first cell where it turns."""
        self._perform((Command.RUN, heading))
        target = neighbour(cell, heading)
        while True:
            yield from self._advance(target, heading, until_m=-SENSE_LEAD_M, stopping=False)
            self._sense(target, heading, along_m=self.odometry.along_m(target, heading))
            side = self._decide(target, heading.opposite, heading)
            if side is heading:
                target = neighbour(target, heading)
                continue
            yield from self._advance(target, heading, until_m=0.0, stopping=True)
            self._perform((Command.STOP, None))
            yield from self.motion.stop()
            self.odometry.snap()
            yield from self._balance_if_needed()
            return target, side

    def _advance(self, target: Cell, heading: Compass, *, until_m: float,
                 stopping: bool) -> Generator[Wheels, Frame, None]:
        """RUN ticks toward target until the robot is until_m past its centre; stopping, the last
        tick is shortened to land there. A wall closer than a centre's reading stops it early."""
        motion, cfg = self.motion, self.config
        tick_m = self.model.linear_speed_m_s(cfg.speed) * self.model.control_period_s
        centre_reading_m = cfg.junction_distance_m - self.model.sensor("front").x_m
        while (remaining_m := until_m - self.odometry.along_m(target, heading)) > 1e-4:
            front = motion.frame.front_m
            if front is not None and front < centre_reading_m - FRONT_GUARD_M:
                log.warning("wall %.3f m ahead before the centre of cell %s: stopping here", front, target)
                return
            speed = cfg.speed if not stopping or remaining_m >= tick_m else cfg.speed * remaining_m / tick_m
            yield from motion.tick(motion.drive_wheels(heading, speed))
            self._fix_from_front(target, heading)

    def _fix_from_front(self, target: Cell, heading: Compass) -> None:
        """A wall measured ahead puts the robot where the grid says that wall is."""
        front = self.motion.frame.front_m
        if front is None:
            return
        pitch, half = self.config.cell_pitch_m, self.config.junction_distance_m
        sensor_m = self.model.sensor("front").x_m
        wall_m = self.odometry.along_m(target, heading) + sensor_m + front
        grid_m = half + round((wall_m - half) / pitch) * pitch
        if abs(wall_m - grid_m) < FRONT_FIX_M:
            self.odometry.set_along(target, heading, grid_m - sensor_m - front)

    def _sense(self, cell: Cell, heading: Compass, *, along_m: float) -> None:
        """Record the front, left and right sides of cell from the newest frame, taken along_m
        past its centre."""
        frame = self.motion.frame
        pitch, half = self.config.cell_pitch_m, self.config.junction_distance_m
        front_limit = half - along_m - self.model.sensor("front").x_m + pitch / 2
        side_limit = half - abs(self.model.sensor("left").y_m) + pitch / 2
        cmap = self.cell_map
        for side, reading, limit in ((heading, frame.front_m, front_limit),
                                     (heading.left, frame.left_m, side_limit),
                                     (heading.right, frame.right_m, side_limit)):
            state = Side.WALL if reading is not None and reading < limit else Side.OPEN
            before = cmap.get(cell, side)
            if cmap.set(cell, side, state) and before is not Side.UNKNOWN:
                log.warning("cell %s %s was sensed %s, now %s", cell, side.name, before.value, state.value)
        cmap.visit(cell)

    def _decide(self, cell: Cell, came_from: Compass | None, heading: Compass) -> Compass:
        """The strategy's side for this cell, with the tree, the decision and the snapshots."""
        self._apply_pending()
        self.cycles += 1
        self.visits.arrive(cell, heading)
        side = self.strategy.decide(cell, came_from, self.cell_map, heading)
        self.visits.leave(cell, side)
        frame = self.motion.frame
        node_cell = self.visits.is_node(cell)
        candidates: list[Pair] = [(Command.RUN if s is heading else Command.ROTATE, s)
                                  for s in self.cell_map.open_sides(cell)]
        chosen: Pair = (Command.RUN if side is heading else Command.ROTATE, side)
        self._publish_decision(frame, mode=Mode(self.strategy.mode), state=State.SENSING if node_cell else State.RUNNING,
                               position=Position.JUNCTION if node_cell else Position.CORRIDOR, candidates=candidates,
                               chosen=chosen)
        log.debug("cell %s facing %s: %s, open %s, chosen %s, node %s", cell, heading.name, self.strategy.mode,
                  [s.name for s in self.cell_map.open_sides(cell)], side.name, self.tree.current.name)
        self._publish_tree(frame)
        self._publish_map(frame, cell, heading)
        return side

    def _rotate(self, side: Compass) -> Generator[Wheels, Frame, None]:
        self._perform((Command.ROTATE, side))
        self.rotations += 1
        if not (yield from self.motion.rotate_to(side)):
            raise ControllerFailure(f"max rotation attempts ({self.config.max_rot_attempts}) "
                                    f"reached turning to {side.name}")

    def _balance_if_needed(self) -> Generator[Wheels, Frame, None]:
        """BALANCE at a stop when a side wall is under safe_side_dist (auto-balancing on)."""
        frame, cfg = self.motion.frame, self.config
        if not cfg.auto_balancing or not any(
                d is not None and d < cfg.safe_side_dist for d in (frame.left_m, frame.right_m)):
            return
        self._perform((Command.BALANCE, None))
        self.balance_events += 1
        log.info("BALANCE %d", self.balance_events)
        if not (yield from self.motion.balance()):
            raise ControllerFailure(f"max rotation attempts ({cfg.max_rot_attempts}) reached while balancing")
        self.odometry.snap()

    # --- bookkeeping -------------------------------------------------------------------

    def _reconfigure(self, config: ControllerConfig) -> None:
        self.priority, _ = check_config(config)
        self.strategy.priority = self.priority

    def _publish_map(self, frame: Frame, cell: Cell, heading: Compass, *, final: bool = False) -> None:
        """Queue a cell-map snapshot when one is due (its size: the cells visited)."""
        changes = self.cell_map.version - self._published_map
        if not snapshot_due(changes=changes, size=len(self.cell_map.visited), final=final):
            return
        self._published_map = self.cell_map.version
        self._events.append(CellMapSnapshot(seq=frame.seq, t_s=frame.t_s, cell=cell, heading=heading.name,
                                            **self.cell_map.to_dict()))

    def _goal(self, frame: Frame) -> Wheels:
        self.visits.finalize()
        if self._algorithm_gen is not None:
            self._algorithm_gen.close()
        tree = self.tree
        self._succeed(frame, f" ({self.strategy.mode}): {tree.number_of_nodes} nodes, {tree.number_of_dead_end} "
                             f"dead ends, {len(self.cell_map.visited)} cells visited")
        return STOP

    def _result_extras(self) -> dict[str, Any]:
        return {"cell_map": self.cell_map.to_dict()}

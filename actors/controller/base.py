"""What every controller kind shares: the run's bookkeeping and what stands between a frame and
the algorithm.

``ControllerBase.step`` is the controller interface's tick: an impossible frame is refused
(``ImpossibleFrames``), the sensors are checked against the motion acting on them
(``SensorGuard``), and the algorithm gets the frame predicted for when its answer starts to act
(``LatencyPredictor``). The tree Controller and the CellController inherit it and implement
``_step``, the algorithm's tick; ``_fail`` and ``_finish`` end a run into its RunResult.
"""

from __future__ import annotations

import logging
from collections.abc import Generator
from typing import Any

from world.robot_model import RobotModel, Wheels
from actors.controller.enums import ControllerFailure, Pair, pair_names
from world.enums import Command
from actors.controller.guard import ImpossibleFrames, SensorGuard
from actors.controller.latency import LatencyPredictor
from actors.controller.motion import STOP, Motion
from actors.controller.tree import Tree
from bridge.logs import TRACE
from bridge.messages import CellMapSnapshot, ControllerConfig, Decision, Frame, RunResult, TreeSnapshot
from world.maze_file import MAX_SIDE

log = logging.getLogger("controller")

MAX_BAD_FRAMES = 20
"""Impossible frames in a row that end a run as a sensor fault (one second at 20 Hz)."""
SNAPSHOT_EVERY = 16
"""A tree or cell-map snapshot waits for size / SNAPSHOT_EVERY changes (at least one)."""


def snapshot_due(*, changes: int, size: int, final: bool = False) -> bool:
    """Whether to publish a snapshot of something of ``size`` elements changed ``changes`` times
    since the last one: a snapshot is O(size), so one per change would make a run's publishing
    O(size^2); one per 1/SNAPSHOT_EVERY of the size keeps it linear. The final one always goes."""
    return changes > 0 and (final or changes >= size // SNAPSHOT_EVERY)


class Performed:
    """What a run performed: every [command, action] and the trajectory (SPEC §6).

    ``com_actions`` keeps every performed pair by names, consecutive duplicates dropped;
    ``trajectory`` keeps the compass action of every pair that is not a ROTATE and has one,
    consecutive duplicates dropped.
    """

    def __init__(self) -> None:
        self.com_actions: list[tuple[str, str | None]] = []
        self.trajectory: list[str] = []

    def record(self, pair: Pair) -> bool:
        """Add a performed pair; True if it differs from the previous one."""
        names = pair_names(pair)
        command, action = pair
        if command is not Command.ROTATE and action is not None:
            if not self.trajectory or self.trajectory[-1] != action.name:
                self.trajectory.append(action.name)
        if self.com_actions and self.com_actions[-1] == names:
            return False
        self.com_actions.append(names)
        return True


class ControllerBase:
    """One run of a controller, fed one frame per tick (a base class)."""

    tree: Tree

    def __init__(self, *, model: RobotModel, config: ControllerConfig) -> None:
        self.model = model
        self.config = config
        self.result: RunResult | None = None
        self.guard = SensorGuard(model=model, pitch_m=config.cell_pitch_m, side_cells=max(config.maze_cells) or MAX_SIDE)
        self.impossible = ImpossibleFrames(limit=MAX_BAD_FRAMES)
        self.latency = LatencyPredictor(model=model)
        self.performed = Performed()
        self.cycles = 0
        self.rotations = 0
        self.balance_events = 0
        self._motion: Motion | None = None
        self._algorithm_gen: Generator[Wheels, Frame, None] | None = None
        self._pending: ControllerConfig | None = None
        self._abort_reason: str | None = None
        self._events: list[Decision | TreeSnapshot | CellMapSnapshot] = []
        self._t0_s: float | None = None
        self._published_version = -1
        self._published_content: tuple[object, ...] | None = None

    @property
    def finished(self) -> bool:
        return self.result is not None

    @property
    def bad_frames(self) -> int:
        """Impossible frames in a row (frame_fault), answered with the wheels off."""
        return self.impossible.in_a_row

    def abort(self, reason: str) -> None:
        """The next step stops the wheels and ends the run as a failure with this reason."""
        self._abort_reason = reason

    def drain_events(self) -> list[Decision | TreeSnapshot | CellMapSnapshot]:
        """The decisions, tree snapshots (and cell maps) to publish since the last call."""
        events, self._events = self._events, []
        return events

    def step(self, frame: Frame) -> Wheels:
        """One control tick: the wheel speeds (left, right rad/s) answering this frame.

        The algorithm sees the frame predicted for when the answer starts to act (one period of
        actuation latency, actors.controller.latency). An impossible frame never reaches it: it
        is answered with the wheels off, and MAX_BAD_FRAMES of them in a row end the run as a
        sensor fault.
        """
        wheels = self._answer(frame)
        self.latency.answered(wheels)
        return wheels

    def _answer(self, frame: Frame) -> Wheels:
        if self.result is not None:
            return STOP
        try:
            fault = self.impossible.refuse(frame)
        except ControllerFailure as exc:
            return self._fail(str(exc), self.impossible.end_frame(frame))
        if fault is not None:
            log.debug("frame %d refused: %s", frame.seq, fault)
            return STOP
        try:
            checked = self.guard.check(frame)  # the sensors against the motion acting on them
        except ControllerFailure as exc:
            return self._fail(str(exc), frame)
        wheels = self._step(self.latency.predict(checked))
        self.guard.commanded(self.latency.acting)
        return wheels

    def _step(self, frame: Frame) -> Wheels:
        """The algorithm's tick on a screened, predicted frame."""
        raise NotImplementedError

    def _fail(self, reason: str, frame: Frame) -> Wheels:
        """End the run as a failure with this reason, at this frame; the wheels off."""
        log.error("FAILURE: %s", reason)
        if self._algorithm_gen is not None:
            self._algorithm_gen.close()
        self._finish(solved=False, failure=reason, frame=frame)
        return STOP

    def _finish(self, *, solved: bool, failure: str | None, frame: Frame) -> None:
        tree = self.tree
        self.result = RunResult(
            solved=solved, failure=failure, t_s=frame.t_s, number_of_nodes=tree.number_of_nodes,
            number_of_dead_end=tree.number_of_dead_end, tree_dict=tree.build_tree_dict(),
            trajectory=list(self.performed.trajectory),
            performed_com_actions=list(self.performed.com_actions),
            rotations=self.rotations, balance_events=self.balance_events, cycles=self.cycles,
            **self._result_extras())

    def _publish_tree(self, frame: Frame, *, final: bool = False) -> None:
        """Queue a tree snapshot when one is due (``snapshot_due``: linear over a run; always the
        first and the final one), with the run's progress so far: a run that ends without the
        controller's result (it died) still has its actions and commands."""
        tree = self.tree
        if not snapshot_due(changes=tree.version - self._published_version, size=tree.number_of_nodes, final=final):
            return
        self._published_version = tree.version
        tree_dict = tree.build_tree_dict()
        content = (tree_dict, tree.current.name, tree.number_of_dead_end)
        if content == self._published_content:  # e.g. only the root became EXPLORED
            return
        self._published_content = content
        self._events.append(TreeSnapshot(
            seq=frame.seq, t_s=frame.t_s, tree_dict=tree_dict, number_of_nodes=tree.number_of_nodes,
            number_of_dead_end=tree.number_of_dead_end, current=tree.current.name,
            trajectory=list(self.performed.trajectory), performed_com_actions=list(self.performed.com_actions),
            rotations=self.rotations, balance_events=self.balance_events, cycles=self.cycles))
        log.log(TRACE, "tree %s", tree_dict)

    def _result_extras(self) -> dict[str, Any]:
        """RunResult fields a controller kind adds (the cell map)."""
        return {}

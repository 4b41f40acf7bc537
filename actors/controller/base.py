"""What every controller kind shares: the tick pipeline and the run's bookkeeping.

A frame first meets the gate, ``ControllerBase.refuse``: an impossible frame (``frame_fault``)
never goes further; it is counted, and MAX_BAD_FRAMES of them in a row end the run as a sensor
fault. ``tick`` answers an admitted frame: the sensors are checked against the motion acting on
them (``SensorGuard``), the frame is predicted for when the answer starts to act
(``LatencyPredictor``), the dead reckoning advances, an abort or the robot-time budget ends the
run, the controller kind looks at the frame (``_on_frame``: the exit gate) and its algorithm, a
generator of wheel speeds, takes the frame. ``step`` is the two in one, for in-process loops.

The tree Controller and the CellController supply ``algorithm``, ``_on_frame`` and
``_reconfigure``; decisions, tree snapshots and cell maps queue up for ``drain_events``, and
``_succeed`` or ``_fail`` end a run into its RunResult.
"""

from __future__ import annotations

import logging
from collections.abc import Generator
from typing import Any, Protocol

import msgspec

from world.robot_model import RobotModel, Wheels
from actors.controller.enums import ControllerFailure, Pair, pair_names
from world.enums import Command, Compass, Mode, Position, State
from actors.controller.guard import SensorGuard, frame_fault
from actors.controller.echoes import EchoFilter
from actors.controller.heading import WallHeading
from actors.controller.latency import LatencyPredictor
from actors.controller.motion import STOP, Motion
from actors.controller.tree import Tree
from bridge.logs import TRACE
from bridge.messages import CellMapSnapshot, ControllerConfig, Decision, Frame, RunResult, TreeSnapshot
from world.dimensions import MAX_SIDE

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


class Reckoning(Protocol):
    """The dead reckoning a tick keeps: advanced by every frame, told every answer."""

    def advance(self, t_s: float, yaw_deg: float) -> None: ...

    def command(self, wheels: Wheels) -> None: ...


class ControllerBase:
    """One run of a controller, fed one frame per tick (a base class)."""

    tree: Tree
    priority: list[Compass]

    def __init__(self, *, model: RobotModel, config: ControllerConfig, reckoning: Reckoning) -> None:
        self.model = model
        self.config = config
        self.reckoning = reckoning
        self.result: RunResult | None = None
        self.guard = SensorGuard(model=model, pitch_m=config.cell_pitch_m, side_cells=max(config.maze_cells) or MAX_SIDE)
        self.latency = LatencyPredictor(model=model)
        self.echoes = EchoFilter(frames=config.confirm_frames)
        self.heading = WallHeading(model=model) if config.wall_heading else None
        self.performed = Performed()
        self.cycles = 0
        self.rotations = 0
        self.balance_events = 0
        self.bad_frames = 0
        """Impossible frames in a row (``frame_fault``), refused by the gate."""
        self._last_good: Frame | None = None
        """The newest admitted frame (where a run ended by impossible frames ends)."""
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
    def motion(self) -> Motion:
        """The run's motion primitives, made on the first admitted frame (the algorithm's)."""
        assert self._motion is not None, "no frame admitted yet"
        return self._motion

    def abort(self, reason: str) -> None:
        """The next tick stops the wheels and ends the run as a failure with this reason."""
        self._abort_reason = reason

    def drain_events(self) -> list[Decision | TreeSnapshot | CellMapSnapshot]:
        """The decisions, tree snapshots (and cell maps) to publish since the last call."""
        events, self._events = self._events, []
        return events

    # --- the tick pipeline ------------------------------------------------------------

    def refuse(self, frame: Frame) -> str | None:
        """The gate every frame meets before it is handled: why it must never reach ``tick`` (one
        line, kind first), or None. A running controller counts the impossible frames in a row;
        the MAX_BAD_FRAMES-th ends the run as a sensor fault, at the last admitted frame."""
        fault = frame_fault(frame)
        if self.result is not None:
            return fault
        if fault is None:
            self.bad_frames = 0
            return None
        self.bad_frames += 1
        log.debug("frame %d refused: %s", frame.seq, fault)
        if self.bad_frames >= MAX_BAD_FRAMES:
            self._fail(f"sensor fault: {fault} ({self.bad_frames} frames in a row)",
                       self._last_good or msgspec.structs.replace(frame, t_s=0.0))
        return fault

    def step(self, frame: Frame) -> Wheels:
        """One control tick in process: the gate, then ``tick``; the wheels off for a refused
        frame (as they act from the next period on, the prediction knows it)."""
        if self.refuse(frame) is None:
            return self.tick(frame)
        self.latency.answered(frame.seq, STOP)
        return STOP

    def tick(self, frame: Frame) -> Wheels:
        """The wheel speeds (left, right rad/s) answering a frame the gate admitted.

        The algorithm sees the frame predicted for when the answer starts to act (one period of
        actuation latency, and the answers still on their way to a body over a slow link:
        actors.controller.latency).
        """
        wheels = self._answer(frame)
        self.latency.answered(frame.seq, wheels)
        return wheels

    def _answer(self, frame: Frame) -> Wheels:
        if self.result is not None:
            return STOP
        self._last_good = frame
        try:
            checked = self.guard.check(frame)  # the sensors against the motion acting on them
        except ControllerFailure as exc:
            return self._fail(str(exc), frame)
        confirmed = self.echoes.confirm(checked)
        if self.heading is not None:
            confirmed = self.heading.correct(confirmed)
        wheels = self._run(self.latency.predict(confirmed))
        self.guard.commanded(self.latency.acting)
        if self.heading is not None:
            self.heading.commanded(self.latency.acting)
        return wheels

    def _run(self, frame: Frame) -> Wheels:
        """The run's tick on a screened, predicted frame: the reckoning, an abort or the budget,
        the controller kind's look at the frame, then its algorithm."""
        if self._t0_s is None:
            self._t0_s = frame.t_s
        self.reckoning.advance(frame.t_s, frame.yaw_deg)
        if self._abort_reason is not None:
            return self._fail(f"aborted: {self._abort_reason}", frame)
        budget_s = (self._pending or self.config).time_budget_s
        if frame.t_s - self._t0_s > budget_s:
            return self._fail(f"robot-time budget of {budget_s:g} s exceeded", frame)
        ended = self._on_frame(frame)
        if ended is not None:
            return ended
        try:
            if self._algorithm_gen is None:
                self._motion = Motion(model=self.model, config=self.config, frame=frame, latency=self.latency)
                self._algorithm_gen = self.algorithm()
                wheels = next(self._algorithm_gen)
            else:
                wheels = self._algorithm_gen.send(frame)
        except StopIteration:
            wheels = STOP
        except ControllerFailure as exc:
            return self._fail(str(exc), frame)
        self.reckoning.command(wheels)
        return wheels

    # --- what a controller kind supplies ------------------------------------------------

    def algorithm(self) -> Generator[Wheels, Frame, None]:
        """The controller's algorithm: yields wheel speeds, receives the next frame; started on
        the first admitted frame (then ``motion`` holds the run's primitives)."""
        raise NotImplementedError

    def _on_frame(self, frame: Frame) -> Wheels | None:
        """What the controller kind makes of a frame before its algorithm takes it (the exit
        gate): the wheels to answer with when the run ended here, else None."""
        return None

    def _reconfigure(self, config: ControllerConfig) -> None:
        """Take the kind-specific parts of a hot-reloaded configuration (``self.config`` is
        still the one it replaces)."""
        raise NotImplementedError

    def _settings(self) -> str:
        """The run's settings for the logs."""
        cfg = self.config
        return f"speed {cfg.speed:g}, rot_speed {cfg.rot_speed:g}, priority {', '.join(c.name for c in self.priority)}"

    # --- bookkeeping --------------------------------------------------------------------

    def _apply_pending(self) -> None:
        """A hot reload, at the start of a cycle: the pending configuration becomes the run's."""
        if self._pending is None:
            return
        config, self._pending = self._pending, None
        self._reconfigure(config)
        self.config = config
        self.echoes.frames = config.confirm_frames
        if self._motion is not None:
            self._motion.config = config
        log.info("configuration reloaded: %s", self._settings())

    def _perform(self, pair: Pair) -> None:
        """Record a performed pair (logged when it differs from the previous one)."""
        if self.performed.record(pair):
            log.debug("performing [%s, %s]%s", *pair_names(pair), self._doing())

    def _doing(self) -> str:
        """What the log line of a performed pair ends with (the controller's state)."""
        return ""

    def _publish_decision(self, frame: Frame, *, mode: Mode, state: State, position: Position,
                          candidates: list[Pair], chosen: Pair) -> Decision:
        """Queue the decision of this cycle, at the tree's current node."""
        decision = Decision(seq=frame.seq, t_s=frame.t_s, mode=mode, state=state, position=position,
                            candidates=[pair_names(p) for p in candidates], chosen=pair_names(chosen),
                            node=self.tree.current.name, cycle=self.cycles)
        self._events.append(decision)
        return decision

    def _succeed(self, frame: Frame, summary: str) -> None:
        """End the run at the exit gate (the tree finalized): the final tree, the result."""
        self._publish_tree(frame, final=True)
        log.info("GOAL REACHED at t=%.2f s%s", frame.t_s, summary)
        self._finish(solved=True, failure=None, frame=frame)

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

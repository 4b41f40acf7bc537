"""The controller core: the report's algorithm() cycle driven one body frame at a time.

``Controller.step(frame)`` answers wheel speeds for each control tick (the pipeline of
``ControllerBase``). Its algorithm() is a generator that keeps the original's blocking structure
(SENSE, THINK, update the tree, ACT with a motion primitive that may span many frames). Decisions
and tree snapshots queue up for ``drain_events``; every failure of SPEC §5 ends the run cleanly
with a one-line reason.
"""

from __future__ import annotations

import logging
from collections.abc import Generator

from world.robot_model import FREENOVE_4WD, RobotModel, Wheels
from bridge.logs import TRACE
from bridge.messages import ControllerConfig, Frame
from actors.controller.enums import ControllerFailure, Pair
from world.enums import Command, Compass, Mode, Position, State
from actors.controller.localisation import LOOP_FAILURE, LoopDetector
from actors.controller.motion import STOP
from actors.controller.policy import DecisionMaker, Route, Status, control_policy
from actors.controller.base import ControllerBase
from actors.controller.tree import Tree
from world.dimensions import MAX_SIDE

log = logging.getLogger("controller")


def check_config(config: ControllerConfig) -> tuple[list[Compass], list[Compass]]:
    """The priority list and the route as compass points; ValueError (one line) if refused."""
    priority = [Compass.parse(name) for name in config.priority_list]
    if sorted(c.name for c in priority) != sorted(c.name for c in Compass):
        raise ValueError(
            f"priority_list {', '.join(config.priority_list)} must name each of NORTH, SOUTH, "
            "EAST, WEST once")
    try:
        route = [Compass.parse(name) for name in config.route]
    except ValueError as exc:
        raise ValueError(f"route: {exc}") from None
    if not all(0 <= side <= MAX_SIDE for side in config.maze_cells):
        raise ValueError(f"maze_cells {list(config.maze_cells)} must each be 0 (unknown) to {MAX_SIDE}")
    return priority, route


class Controller(ControllerBase):
    """The Sense-Think-Act controller of one run (SPEC §5–§6), fed one frame per tick."""

    def __init__(self, *, config: ControllerConfig, model: RobotModel = FREENOVE_4WD) -> None:
        self.priority, route = check_config(config)
        self.loops = LoopDetector(pitch_m=config.cell_pitch_m, model=model)
        """Dead reckoning on the cell grid, to end cleanly on a maze with loops."""
        super().__init__(model=model, config=config, reckoning=self.loops)
        self.route = Route(actions=route if config.intelligence == "high" else [])
        """Intelligence high's known way to the exit, taken at Start (a reload keeps it)."""
        self.tree = Tree()
        self.status = Status()
        self._decider = DecisionMaker(seed=config.seed)
        self._gate_seen = False

    # --- the interface the actor calls -------------------------------------------------

    def configure(self, config: ControllerConfig) -> None:
        """Hot reload: the new configuration applies from the next cycle."""
        check_config(config)
        self._pending = config

    def _on_frame(self, frame: Frame) -> None:
        """The exit gate is remembered; the algorithm ends the run at its next cycle."""
        self._gate_seen = self._gate_seen or frame.gate

    # --- the algorithm -----------------------------------------------------------------

    def algorithm(self) -> Generator[Wheels, Frame, None]:
        """The report's algorithm() in a loop: goal check, SENSE, THINK, update tree, ACT."""
        motion = self.motion
        log.info("controller started: %s, auto_balancing %s", self._settings(),
                 "on" if self.config.auto_balancing else "off")
        self._publish_tree(motion.frame)
        if self.config.confirm_frames > 1:  # a lost first echo is no opening: confirm before deciding
            yield from motion.pause(self.config.confirm_frames * self.model.control_period_s)
        while True:
            self._apply_pending()
            frame = motion.frame
            if self._gate_seen:
                self.tree.finalize()
                self._succeed(frame, f": {self.tree.number_of_nodes} nodes, {self.tree.number_of_dead_end} dead ends")
                return
            self.cycles += 1
            arrived_exploring = self.status.mode is Mode.EXPLORING
            # THINK
            actions, candidates = control_policy(self.status, frame, self.tree, self.config)
            sensing = self.status.state is State.SENSING
            if sensing and (cell := self.loops.sensing(exploring=arrived_exploring)) is not None:
                log.warning("exploring a new branch led back into cell %s (from the start): a loop", cell)
                raise ControllerFailure(LOOP_FAILURE)
            chosen = self._follow_route(actions, candidates) if sensing else None
            if chosen is None:
                chosen = self._decider.decide(candidates, priority=self.priority,
                                              intelligence=self.config.intelligence, sensing=sensing)
            # update of the tree (only when sensing)
            if sensing:
                self.update_tree(actions, chosen[1])
            self._decided(frame, candidates, chosen)
            self._publish_tree(frame)
            # ACT
            before = motion.frame
            yield from self.do_action(chosen)
            if motion.frame is before:  # every cycle consumes at least one frame
                yield from motion.tick(STOP)

    def update_tree(self, actions: list[Compass], chosen: Compass | None) -> None:
        """The report's update_tree: EXPLORING adds children, ESCAPING marks dead ends."""
        tree = self.tree
        if self.status.mode is Mode.EXPLORING:
            heading = Compass.nearest(self.motion.frame.yaw_deg)
            for node in tree.update_exploring(actions, chosen, heading,
                                              only_chosen=self.route.active):
                log.debug("added %s toward %s", node.name, node.action and node.action.name)
        else:
            node = tree.current
            if tree.update_escaping(chosen):
                log.info("DEAD END %s (%d so far): back to %s", node.name,
                         tree.number_of_dead_end, tree.current.name)
        if log.isEnabledFor(TRACE):
            log.log(TRACE, "current node %s", tree.current.describe())

    def _follow_route(self, actions: list[Compass], candidates: list[Pair]) -> Pair | None:
        """Intelligence high at SENSING: the route's next action, or None to decide as low.

        The route is dropped (once, logged) when it led into a dead end, is exhausted before
        the exit, or wants a side that is not open; the sides it left out of the tree are then
        added as OBSERVED so that the low exploration from here on misses none.
        """
        route = self.route
        if not route.active:
            return None
        if self.status.mode is Mode.ESCAPING:
            self._drop_route(f"it led into a dead end at {self.tree.current.name}")
            return None
        if not actions:  # the START of the run: no side to choose yet
            return None
        chosen = route.take(candidates)
        if chosen is None:
            self._drop_route(f"at {self.tree.current.name}: {route.why_not(candidates)}")
        return chosen

    def _drop_route(self, reason: str) -> None:
        self.route.active = False
        added = self.tree.reveal()
        log.warning("ROUTE DROPPED (%s): exploring as low from here, %d side(s) added to the tree",
                    reason, len(added))

    def do_action(self, pair: Pair) -> Generator[Wheels, Frame, None]:
        """ACT: record the pair and perform it with its motion primitive."""
        motion, status = self.motion, self.status
        self._perform(pair)
        command, action = pair
        if command is Command.START:
            yield from motion.tick(STOP)
        elif command is Command.RUN:
            status.state = State.RUNNING
            assert action is not None
            yield from motion.run(action)
        elif command is Command.STOP:
            yield from motion.stop()
            status.state = State.STOPPED
        elif command is Command.GO_TO_JUNCTION:
            assert action is not None
            yield from motion.go_to_junction(action)
            status.state, status.position = State.SENSING, Position.JUNCTION
        elif command is Command.ROTATE:
            self.rotations += 1
            if status.state is not State.STARTING:
                status.state = State.ROTATING
            assert action is not None
            if not (yield from motion.rotate_to(action)):
                raise ControllerFailure(f"max rotation attempts ({self.config.max_rot_attempts}) "
                                        f"reached turning to {action.name}")
        elif command is Command.BALANCE:
            self.balance_events += 1
            log.info("BALANCE %d", self.balance_events)
            if not (yield from motion.balance()):
                raise ControllerFailure(f"max rotation attempts ({self.config.max_rot_attempts}) "
                                        "reached while balancing")

    # --- bookkeeping -------------------------------------------------------------------

    def _reconfigure(self, config: ControllerConfig) -> None:
        self.priority, _ = check_config(config)
        if self.route.active and config.intelligence != "high":
            self._drop_route(f"intelligence is now {config.intelligence}")
        if config.seed != self.config.seed:
            self._decider.reseed(config.seed)

    def _settings(self) -> str:
        return f"{super()._settings()}, intelligence {self._intelligence_text()}"

    def _doing(self) -> str:
        return f" {self.status.describe()}"

    def _intelligence_text(self) -> str:
        """The intelligence for the logs: mid with its seed, high with its route."""
        cfg = self.config
        if cfg.intelligence == "mid":
            return f"mid (seed {cfg.seed})"
        if cfg.intelligence == "high":
            return (f"high (route of {len(self.route.actions)} actions)" if self.route.active
                    else "high (no route: exploring as low)")
        return cfg.intelligence

    def _decided(self, frame: Frame, candidates: list[Pair], chosen: Pair) -> None:
        st = self.status
        decision = self._publish_decision(frame, mode=st.mode, state=st.state, position=st.position,
                                          candidates=candidates, chosen=chosen)
        if log.isEnabledFor(TRACE):
            log.log(TRACE, "cycle %d t=%.2f %s candidates %s chosen %s node %s front %s left %s "
                    "right %s yaw %.2f", self.cycles, frame.t_s, st.describe(),
                    decision.candidates, list(decision.chosen), decision.node, frame.front_m,
                    frame.left_m, frame.right_m, frame.yaw_deg)

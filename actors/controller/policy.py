"""The report's control policy and decision-making policy (SPEC §5).

``control_policy`` reads one frame, the robot's (state, position, mode) and the tree, updates the
status the way the original did, and returns the compass actions (for the tree) and the candidate
[command, action] pairs; ``DecisionMaker`` picks one pair by the priority list and intelligence;
``Route`` is intelligence high's known way to the exit.
"""

from __future__ import annotations

import logging
import random
from dataclasses import dataclass

from bridge.logs import TRACE
from bridge.messages import ControllerConfig, Frame
from actors.controller.enums import ControllerFailure, NodeType, Pair
from world.enums import Command, Compass, Mode, Position, State
from actors.controller.tree import SLOT_ORDER, Tree

log = logging.getLogger("controller")


@dataclass(kw_only=True)
class Status:
    """The robot's (state, position, mode) and what the policy must remember between cycles."""

    state: State = State.STARTING
    position: Position = Position.UNKNOWN
    mode: Mode = Mode.EXPLORING
    saved: tuple[State, Position, Mode] | None = None
    """The triple to restore once a balancing is over."""
    walled_in_once: bool = False
    """Walls in front, left and right were seen once at the start (twice is "stuck")."""

    def describe(self) -> str:
        return f"({self.state.name}, {self.position.name}, {self.mode.name})"


FRONT_HYSTERESIS_M = 0.05
"""Standing still, the front counts as open only this much beyond safe_dist: the robot stops
just under safe_dist, and a noisy reading just over it must not open a wall it stopped for."""


def front_clear(frame: Frame, config: ControllerConfig, *, standing: bool = False) -> bool:
    """The front is open, or its wall is farther than safe_dist (plus the hysteresis when the
    robot is standing still to decide)."""
    margin_m = FRONT_HYSTERESIS_M if standing else 0.0
    return frame.front_m is None or frame.front_m > config.safe_dist + margin_m


def control_policy(status: Status, frame: Frame, tree: Tree,
                   config: ControllerConfig) -> tuple[list[Compass], list[Pair]]:
    """The compass actions available (for the tree) and the candidate pairs of this cycle.

    Updates status in place as the original did (SPEC §5, steps 1–6). Raises ControllerFailure on
    the original's exit paths (stuck at the start, fully explored).
    """
    heading = Compass.nearest(frame.yaw_deg)
    left_open, right_open = frame.left_m is None, frame.right_m is None

    # 1. auto-balancing: a side too close saves the triple; once clear it is restored
    if config.auto_balancing and any(
        d is not None and d < config.safe_side_dist for d in (frame.left_m, frame.right_m)
    ):
        if status.state is not State.BALANCING:
            status.saved = (status.state, status.position, status.mode)
            log.debug("side too close (left %s, right %s): BALANCING", frame.left_m, frame.right_m)
        status.state = State.BALANCING
        return [], [(Command.BALANCE, None)]
    if status.state is State.BALANCING:
        if status.saved is not None:
            status.state, status.position, status.mode = status.saved
        status.saved = None
        log.log(TRACE, "balancing over, restored %s", status.describe())

    # 2. initial alignment: the back against a wall
    if status.state is State.STARTING and status.position is Position.UNKNOWN:
        if front_clear(frame, config, standing=True):
            if left_open == right_open:
                status.position = Position.INITIAL
                return [], [(Command.START, None)]
            # one side wall: turn so that it ends up behind
            return [], [(Command.ROTATE, heading.right if right_open else heading.left)]
        if not left_open and not right_open:
            if status.walled_in_once:
                raise ControllerFailure("stuck at the start: walls in front, left and right")
            status.walled_in_once = True
        return [], [(Command.ROTATE, heading.opposite)]

    # 3. aligned: start sensing
    if status.state is State.STARTING and status.position is Position.INITIAL:
        status.state = State.SENSING
        status.position = (Position.CORRIDOR if not left_open and not right_open
                           else Position.JUNCTION)
        return [], [(Command.START, None)]

    # 4. a rotation just finished: run on toward the heading
    if status.state is State.ROTATING:
        return [heading], [(Command.RUN, heading)]

    # 5. stopped or sensing: decide where to go
    if status.state in (State.STOPPED, State.SENSING):
        status.state = State.SENSING
        if left_open or right_open:
            # standing at an open side is standing in a junction, however the robot got here
            # (a front wall may stop it before a late-seen opening does): running on from here
            # the open side behind is no new junction
            status.position = Position.JUNCTION
        if status.mode is Mode.EXPLORING:
            return _exploring(status, frame, tree, config, heading)
        return _escaping(tree, heading)

    # 6. running
    if status.state is State.RUNNING:
        if status.mode is Mode.ESCAPING and tree.current.type is NodeType.OBSERVED:
            status.mode = Mode.EXPLORING
            log.info("back on unexplored ground at %s: EXPLORING", tree.current.name)
        if status.position is Position.JUNCTION and not left_open and not right_open:
            status.position = Position.CORRIDOR
        if status.position is Position.CORRIDOR and (left_open or right_open):
            return [heading], [(Command.GO_TO_JUNCTION, heading)]
        if front_clear(frame, config):
            return [heading], [(Command.RUN, heading)]
        return [], [(Command.STOP, None)]
    return [], []


def _exploring(status: Status, frame: Frame, tree: Tree, config: ControllerConfig,
               heading: Compass) -> tuple[list[Compass], list[Pair]]:
    """Every open side is a candidate, listed right, left, front; none is a dead end."""
    actions: list[Compass] = []
    candidates: list[Pair] = []
    if frame.right_m is None:
        actions.append(heading.right)
        candidates.append((Command.ROTATE, heading.right))
    if frame.left_m is None:
        actions.append(heading.left)
        candidates.append((Command.ROTATE, heading.left))
    if front_clear(frame, config, standing=True):
        actions.append(heading)
        candidates.append((Command.RUN, heading))
    if candidates:
        return actions, candidates
    status.mode = Mode.ESCAPING
    node = tree.current
    log.info("dead end at %s: ESCAPING", node.name)
    if node.action is None:
        raise ControllerFailure("no action available: walled in at the start")
    return [], [(Command.ROTATE, node.action.opposite)]


def _escaping(tree: Tree, heading: Compass) -> tuple[list[Compass], list[Pair]]:
    """The current node's OBSERVED children, else back the way the current node was entered."""
    node = tree.current
    candidates: list[Pair] = [
        (Command.RUN if child.action is heading else Command.ROTATE, child.action)
        for slot in SLOT_ORDER
        if (child := node.children.get(slot)) is not None and child.type is NodeType.OBSERVED
    ]
    if candidates:
        return [], candidates
    if node.action is None:
        raise ControllerFailure("maze fully explored, no exit")
    return [], [(Command.ROTATE, node.action.opposite)]


class DecisionMaker:
    """decision_making_policy: one candidate is taken; otherwise the first by priority.

    ``low`` walks the configured priority list; ``mid`` walks a fresh permutation of it at each
    SENSING decision, drawn from a generator seeded by the configuration (reproducible).
    """

    def __init__(self, *, seed: int) -> None:
        self.seed = seed
        self._rng = random.Random(seed)

    def reseed(self, seed: int) -> None:
        """Restart the random permutations from a new seed."""
        self.seed = seed
        self._rng = random.Random(seed)

    def decide(self, candidates: list[Pair], *, priority: list[Compass], intelligence: str,
               sensing: bool) -> Pair:
        """The chosen pair; ControllerFailure when no candidate matches the priority list."""
        order = priority
        if intelligence == "mid" and sensing:
            order = self._rng.sample(priority, len(priority))
            log.log(TRACE, "random priority: %s", ", ".join(c.name for c in order))
        if len(candidates) == 1:
            return candidates[0]
        for compass in order:
            for pair in candidates:
                if pair[1] is compass:
                    return pair
        names = ", ".join(f"[{c.name}, {a.name if a else None}]" for c, a in candidates)
        raise ControllerFailure(f"no action available among [{names}]")


class Route:
    """Intelligence high: the k-th SENSING decision that explores takes the route's k-th action.

    ``take`` answers the candidate toward that action, or None when the route cannot go on
    (exhausted, or the action is not an open side: the maze is not the one the route was
    learned on); the caller then drops the route and decides as ``low``.
    """

    def __init__(self, *, actions: list[Compass]) -> None:
        self.actions = list(actions)
        self.step = 0
        self.active = bool(self.actions)

    def take(self, candidates: list[Pair]) -> Pair | None:
        """The candidate toward the next action of the route (and step on), or None."""
        if self.step >= len(self.actions):
            return None
        wanted = self.actions[self.step]
        pair = next((p for p in candidates if p[1] is wanted), None)
        if pair is not None:
            self.step += 1
        return pair

    def why_not(self, candidates: list[Pair]) -> str:
        """Why ``take`` answered None, in one line."""
        if self.step >= len(self.actions):
            return f"all {len(self.actions)} actions followed and the exit not reached"
        open_sides = ", ".join(a.name for _, a in candidates if a is not None) or "none"
        return (f"action {self.step + 1} of {len(self.actions)} is {self.actions[self.step].name} "
                f"but the open sides are {open_sides}")
